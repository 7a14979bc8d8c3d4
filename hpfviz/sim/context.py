"""What one run needs, prepared once (:class:`Context`), and the :class:`SimResult` assembled
from a run's series (:func:`assemble`): the field, the controller, the robot model, the exact
collision geometry, the goal, the timing caps; the guidance sampler of a grid field
(:class:`GridGuidance`); the energy series and the metrics.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import replace
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from .. import limits
from ..control.base import Controller, make_controller, scaled_guidance
from ..errors import UserError
from ..field.contracts import FaceFluxField, GuidanceField, Point, as_guidance_field
from ..field.engine import field_for_scenario
from ..field.geometry import Circle, Rect, Shape, signed_clearance
from ..field.grid import Grid
from ..field.sampling import all_finite, sample_rt
from ..robots import MODELS
from .metrics import SETTLING_FRACTION, Metrics, compute_metrics, max_deviation
from .result import Event, SimResult, Status

DEFAULT_DT_S = 0.01
DEFAULT_DURATION_S = 600.0
REST_SPEED_MPS = 0.02
STALL_SPEED_MPS = 1e-3
STALL_TIME_S = 2.0

F64 = npt.NDArray[np.float64]
SlipWindow = dict[str, Any]
"""``{"wheel": "right"|"left", "t0": s, "t1": s}``: that wheel transmits nothing in [t0, t1]."""
Slip = SlipWindow | Sequence[SlipWindow]


def resolve_controller(controller: str | Controller[Any], params: dict[str, Any] | None = None) -> Controller[Any]:
    """A controller instance from a name and parameters (or an instance, returned as is)."""
    if isinstance(controller, Controller):
        if params:
            return type(controller)({**controller.params, **params})
        return controller
    return make_controller(controller, params or {})


def check_timing(duration: float, dt: float) -> int:
    """Validate the horizon [s] and step [s] against the caps; return the number of steps."""
    for name, v in (("duration", duration), ("dt", dt)):
        if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise UserError(f"{name} must be a finite number > 0 s, got {v!r}")
    if duration > limits.MAX_DURATION_S:
        raise UserError(f"duration {duration:g} s exceeds the cap MAX_DURATION_S = {limits.MAX_DURATION_S:g} s "
                        "(set HPFVIZ_MAX_DURATION_S to raise it)")
    if dt > duration:
        raise UserError(f"dt {dt:g} s is longer than the duration {duration:g} s")
    steps = math.ceil(duration / dt - 1e-9)
    if steps > limits.MAX_STEPS:
        raise UserError(f"duration / dt = {steps} steps exceeds the cap MAX_STEPS = {limits.MAX_STEPS} "
                        "(raise dt, shorten the duration, or set HPFVIZ_MAX_STEPS)")
    return steps


def check_slip(slip: Slip | None, model: Any) -> SlipWindow | list[SlipWindow] | None:
    """Validate ``slip`` (one window dict or a list of them) for ``model``; UserError if bad."""
    if slip is None:
        return None
    wins = [slip] if isinstance(slip, dict) else slip
    if not isinstance(wins, (list, tuple)) or not wins:
        raise UserError('slip must be {"wheel": "right"|"left", "t0": s, "t1": s} or a list of such windows')
    for w in wins:
        if not isinstance(w, dict) or set(w) != {"wheel", "t0", "t1"}:
            raise UserError('slip must be {"wheel": "right"|"left", "t0": s, "t1": s} or a list of such windows')
        if w["wheel"] not in ("right", "left"):
            raise UserError(f"slip.wheel must be 'right' or 'left', got {w['wheel']!r}")
        t0, t1 = w["t0"], w["t1"]
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (t0, t1)) or not 0 <= t0 <= t1:
            raise UserError(f"slip window needs 0 <= t0 <= t1 [s], got t0={t0!r}, t1={t1!r}")
    if not hasattr(model, "apply_slip"):
        raise UserError(f"wheel slip applies to the diff-drive models only, not to {model.name}")
    return slip if isinstance(slip, dict) else [dict(w) for w in wins]


class GridGuidance:
    """Lean sampler of a face-flux grid field's guidance ``faces (ny, nx, 6)``, identical to
    ``Field.guidance`` (:func:`hpfviz.field.sampling.sample_faces`) but without its per-call
    overhead: the single-robot loop calls it 4 times per RK4 step.  A
    :class:`~hpfviz.field.contracts.FaceFluxField` itself: ``faces`` is ``d``, the field's face
    values with NaN as 0 (what the compiled kernel reads), the rest is the field's."""

    def __init__(self, field: FaceFluxField):
        if field.grid is None:
            raise ValueError("GridGuidance samples a grid field; this field has no grid")
        self.field = field
        faces = np.asarray(field.faces, dtype=float)
        # the kernel reads the faces with NaN as 0: a copy only for faces that hold a non-finite value
        finite = faces.flags.c_contiguous and all_finite(faces)
        self.d: F64 = faces if finite else np.ascontiguousarray(np.nan_to_num(faces))
        self.h = float(field.grid.resolution)
        self.ih = 1.0 / self.h  # as the compiled kernel: x * (1/h), so both pick the same cell at a face
        self.ny, self.nx = self.d.shape[:2]
        self.grid: Grid | None = field.grid
        self.goal: Point | None = field.goal
        self.faces = self.d

    @property
    def equilibrium(self) -> Point | None:
        return self.field.equilibrium

    @property
    def descent(self) -> np.ndarray | None:
        return self.field.descent

    @property
    def potential(self) -> np.ndarray | None:
        return self.field.potential

    def guidance(self, points: npt.ArrayLike, t: float | None = None, unit: bool = False) -> np.ndarray:
        p = np.atleast_2d(points)
        if len(p) != 1 or unit:
            return self.field.guidance(p, t=t, unit=unit)
        gx, gy = sample_rt(self.d, self.ih, float(p[0, 0]), float(p[0, 1]))
        return np.array([[gx, gy]])

    def potential_at(self, points: npt.ArrayLike, t: float | None = None) -> np.ndarray | None:
        return self.field.potential_at(points, t)

    def trace(self, start: Sequence[float] | npt.NDArray[np.floating[Any]]) -> np.ndarray | None:
        return self.field.trace(start)

    def extra_metrics(self, result: SimResult) -> dict[str, Any]:
        return self.field.extra_metrics(result)


class Context:
    """Everything one run needs, prepared once: field, controller, model, geometry, goal.

    ``scenario`` and ``field`` are duck-typed (see :func:`hpfviz.sim.simulate`); the robot model is
    the entry of :data:`hpfviz.robots.MODELS` the controller names."""

    def __init__(self, scenario: Any, controller: str | Controller[Any] = "nadf", params: dict[str, Any] | None = None,
                 field: Any = None, duration: float | None = None, dt: float | None = None, slip: Slip | None = None,
                 x0: npt.ArrayLike | None = None):
        self.scenario = scenario
        self.controller = resolve_controller(controller, params)
        if field is None:
            field = field_for_scenario(scenario)  # a grid solve runs scenario.check_layout()
        field = self.field = as_guidance_field(field, goal=getattr(scenario, "goal", None))
        self.analytic = field.grid is None
        # the lean sampler of a grid field's faces, else the field itself
        self.sampler: GridGuidance | GuidanceField = (GridGuidance(field) if isinstance(field, FaceFluxField)
                                                      and not self.analytic else field)
        entry = MODELS.get(self.controller.model)
        if entry is None:
            raise UserError(f"controller {self.controller.name} drives the {self.controller.model} model, "
                            f"which is not available; models: {', '.join(sorted(MODELS))}")
        self.model: Any = entry.for_scenario(scenario) if hasattr(entry, "for_scenario") else entry
        self.mass = float(getattr(getattr(self.model, "params", None), "mass", 1.0))  # [kg], 1 for massless models
        robot_kind = getattr(getattr(scenario, "robot", None), "kind", None)
        if robot_kind is not None and robot_kind != self.controller.robot:
            raise UserError(f"controller {self.controller.name} is for a {self.controller.robot} robot, "
                            f"but the scenario's robot is {robot_kind!r}")
        self.duration = float(DEFAULT_DURATION_S if duration is None else duration)
        self.dt = float(DEFAULT_DT_S if dt is None else dt)
        self.steps = check_timing(self.duration, self.dt)
        self.slip = check_slip(slip, self.model)
        self.goal: F64 | None = None if field.goal is None else np.asarray(field.goal, dtype=float)
        # the unit scaling tapers toward the guidance's rest point (the goal point of a grid field)
        eq = field.equilibrium
        self.taper_goal = self.goal if eq is None else np.asarray(eq, dtype=float)
        # an analytic field (the road) has no walls: the world border is not an obstacle there
        world = None if self.analytic else getattr(scenario, "world", None)
        # exact collision geometry: obstacles, plus a map's blocked cells when the scenario has one
        shapes_of = getattr(scenario, "collision_shapes", None) or getattr(scenario, "shapes", None)
        self.shapes: list[Shape] = shapes_of() if shapes_of is not None else []
        self.width = getattr(world, "width", math.inf) if world is not None else math.inf
        self.height = getattr(world, "height", math.inf) if world is not None else math.inf
        self.x0: F64 = (np.asarray(self.model.initial_state(scenario), dtype=float) if x0 is None
                        else np.asarray(x0, dtype=float))
        self.start = self.x0[:2].copy()
        self.eps = None if self.goal is None else SETTLING_FRACTION * float(np.hypot(*(self.start - self.goal)))
        self._lb: tuple[F64, float] | None = None
        self.controller.bind({"scenario": scenario, "field": field, "shapes": self.shapes, "width": self.width,
                              "height": self.height, "goal": self.goal, "model": self.model})

    # -- the closed loop --------------------------------------------------------------
    def control(self, t: float, state: F64) -> F64:
        """Control (N, m) at time t [s] for states (N, n)."""
        pos = self.model.position(state)
        ug = scaled_guidance(self.sampler, pos, t, self.controller.p, self.taper_goal)
        u: F64 = self.controller(t, state, ug)
        if self.slip is not None:
            u = self.model.apply_slip(u, t, self.slip)
        return u

    def deriv(self, t: float, state: F64) -> tuple[F64, F64]:
        u = self.control(t, state)
        dstate: F64 = self.model.rhs(state, u)
        return dstate, u

    def clearance(self, points: F64) -> F64:
        """Signed clearance (N,) [m] of ``points`` (N, 2) to the exact geometry (< 0: collision)."""
        if len(points) == 1 and math.isfinite(self.width):
            return np.array([self._clearance1(float(points[0, 0]), float(points[0, 1]))])
        if not self.shapes and not math.isfinite(self.width):
            return np.full(len(points), math.inf)
        if not math.isfinite(self.width):  # shapes only (analytic field)
            nearest: F64 = np.min([s.signed_distance(points) for s in self.shapes], axis=0)
            return nearest
        return signed_clearance(points, self.shapes, self.width, self.height)

    def taper_goal_array(self) -> F64:
        return np.zeros(2) if self.taper_goal is None else np.asarray(self.taper_goal, dtype=float)

    def clearance_grid(self) -> tuple[F64, float]:
        """(lower bound of the shape clearance per cell (ny, nx) [m], cell size [m]) for the kernel;
        cached per field and geometry (a precomputation like the descent array)."""
        if self._lb is None:
            from .kernels import clearance_bound

            grid = self.field.grid
            if grid is None:
                raise ValueError("the clearance grid needs a grid field; this field has no grid")
            try:
                cache = _LB_CACHE.setdefault(self.field, {})
            except TypeError:  # not weak-referenceable
                cache = {}
            key = tuple(self.shapes)
            if key not in cache:
                cache.clear()  # one geometry per field at a time
                cache[key] = (clearance_bound(self.shapes, grid), float(grid.resolution))
            self._lb = cache[key]
        return self._lb

    def _clearance1(self, x: float, y: float) -> float:
        # scalar fast path of signed_clearance (same formulas); polygons use the vectorised code
        best = min(x, self.width - x, y, self.height - y)
        for s in self.shapes:
            if isinstance(s, Rect):
                qx = abs(x - (s.x + 0.5 * s.w)) - 0.5 * s.w
                qy = abs(y - (s.y + 0.5 * s.h)) - 0.5 * s.h
                d = math.hypot(max(qx, 0.0), max(qy, 0.0)) + min(max(qx, qy), 0.0)
            elif isinstance(s, Circle):
                d = math.hypot(x - s.x, y - s.y) - s.r
            else:
                x0, y0, x1, y1 = s.bounds
                if max(x0 - x, x - x1, y0 - y, y - y1) >= best:
                    continue  # its bounding box is farther than the best so far
                d = float(s.signed_distance(np.array([[x, y]]))[0])
            best = min(best, d)
        return best

    def velocity(self, state: F64, dstate: F64) -> F64:
        v: F64 | None = self.model.velocity(state)
        return dstate[:, 0:2] if v is None else v

    def energy(self, t: F64, states: F64, velocities: F64) -> tuple[F64 | None, str | None, F64 | None]:
        """Energy series of a point robot (see :mod:`hpfviz.sim.metrics`); None for other models.

        Returns ``(E (T,), kind, E_work (T,))`` [J]: E = K·V(x) + ½ m |ẋ|² with V sampled from
        the field (raw scaling; kinetic only in the unit scaling), and the work form
        E_work = E(0) − ∫ u_gᵀẋ dt + ½ m |ẋ|² − ½ m |ẋ(0)|² (trapezoid over the samples), whose
        rate is exactly ẋᵀu_d, so its rises measure integration error only."""
        if self.controller.model not in ("point-kinematic", "point-dynamic") or len(t) == 0:
            return None, None, None
        kin = 0.5 * self.mass * (velocities**2).sum(axis=1)
        if self.controller.model == "point-kinematic":
            kin = np.zeros(len(states))  # massless: the velocity is commanded, not stored
        p = self.controller.p
        E, kind = kin, "kinetic"
        if p.scaling == "raw":
            V = self.field.potential_at(states[:, 0:2])
            V = None if V is None else np.asarray(V, dtype=float)
            if V is not None and np.all(np.isfinite(V)):
                E, kind = p.K * V + kin, "K*V + kinetic"
        ug = scaled_guidance(self.field, states[:, 0:2], None, p, self.taper_goal)
        pw = np.einsum("ij,ij->i", ug, velocities)
        work = np.concatenate([[0.0], np.cumsum(0.5 * (pw[1:] + pw[:-1]) * np.diff(t))])
        return E, kind, E[0] - work + kin - kin[0]


_TRACE_CACHE: weakref.WeakKeyDictionary[GuidanceField, dict[Point, F64 | None]] = weakref.WeakKeyDictionary()
_LB_CACHE: weakref.WeakKeyDictionary[GuidanceField, dict[tuple[Shape, ...], tuple[F64, float]]] = (
    weakref.WeakKeyDictionary())


def kinematic_path(field: GuidanceField, start: Sequence[float] | F64) -> F64 | None:
    """``field.trace(start)`` (M, 2) [m], cached per field and start; None if unavailable."""
    key = (round(float(start[0]), 12), round(float(start[1]), 12))
    try:
        cache = _TRACE_CACHE.setdefault(field, {})
    except TypeError:  # not weak-referenceable
        cache = {}
    if key not in cache:
        try:
            path = field.trace(key)
            cache[key] = None if path is None else np.asarray(path, dtype=float)
        except Exception:
            cache[key] = None
    return cache[key]


def check_record_every(record_every: Any) -> int:
    """``record_every`` if it is an integer >= 1 (keep every n-th step in the series), else :class:`UserError`."""
    if not isinstance(record_every, int) or record_every < 1:
        raise UserError(f"record_every must be an integer >= 1, got {record_every!r}")
    return record_every


def assemble(ctx: Context, t: F64, xs: F64, us: F64, vs: F64, cs: F64, status: Status, events: list[Event],
             collision_time: float | None, method: str, record_every: int = 1) -> SimResult:
    energy, kind, energy_work = ctx.energy(t, xs, vs)
    deviation = None
    if ctx.goal is not None:
        deviation = max_deviation(xs[:, 0:2], kinematic_path(ctx.field, ctx.start))
    metrics = compute_metrics(t, xs[:, 0:2], vs, us, cs, ctx.start, ctx.goal, status, collision_time, energy, kind,
                              deviation, energy_work)
    keep: slice | npt.NDArray[np.intp] = slice(None)
    if record_every > 1 and len(t) > 2:
        idx = np.arange(0, len(t), record_every)
        if idx[-1] != len(t) - 1:
            idx = np.append(idx, len(t) - 1)
        keep = idx
    res = SimResult(t=t[keep], states=xs[keep], controls=us[keep], status=status, events=events, metrics=metrics,
                    controller=ctx.controller.name, params=ctx.controller.params,
                    state_names=tuple(ctx.model.state_names), control_names=tuple(ctx.model.control_names),
                    model=ctx.controller.model, dt=ctx.dt, method=method,
                    energy=None if energy is None else energy[keep], clearance=cs[keep],
                    energy_work=None if energy_work is None else energy_work[keep])
    extra = ctx.field.extra_metrics(res)
    if extra:
        # the field's own metrics (e.g. the road's RoadMetrics) join the run's
        res = replace(res, metrics=cast(Metrics, {**res.metrics, **extra}))
    return res
