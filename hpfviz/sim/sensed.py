"""Runs whose field changes as they go: a robot with a sensor, or a world with moving obstacles.

:func:`sensed_stepper` builds a :class:`SensedStepper`, the fixed-step RK4 loop of
:class:`~hpfviz.sim.stepper.Stepper` with one extra act before every step:

* **Collisions** use the moving geometry: the static obstacles and map cells, plus every mover
  placed at the end of the step (``WorldGeometry.shapes_at``).
* **With a sensor** (``scenario.sensor``) a scan is cast every ``1 / rate_hz`` s of simulated
  time, the first at t = 0, from the robot's pose (the heading of a diff-drive robot; a point
  robot's heading is its velocity direction) against the true world at that time, with noise
  drawn from a generator seeded by ``seed``.  The belief (:class:`hpfviz.sensing.Belief`, on
  the field's grid, with the field's ``inflate``) folds it in; when the mask the solve sees
  changed, the field is re-solved from the robot's position
  (:class:`hpfviz.field.replan.Replanner`, warm-started) and the controller follows it from
  this step on.  The first field is solved on the belief after the first scan.  A mover is seen
  only where a ray hits it.
* **Without a sensor, with movers** the robot knows the world: the field is re-solved every
  ``1 / field.replan_hz`` s on the static mask OR the movers' cells at that time.

When the goal is cut off from the robot: in a static world (only a sensor's discoveries change the
mask) the run ends with status ``unreachable`` and an ``unreachable`` event; in a world with movers,
which may open the way again, the last field is kept and the next change is tried.

The result is :class:`~hpfviz.sim.result.SimResult` with ``history`` (replan times and solve
times, the belief diffs) and the metrics ``replans``, ``resolve_ms_median``, ``resolve_ms_p95``,
``discovered_cells``, ``unknown_cells_final``.  Deterministic for a scenario and a seed (the
solve times aside).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from ..control.base import Controller
from ..errors import UserError
from ..field._jit import jit
from ..field.contracts import FaceFluxField, as_guidance_field
from ..field.deferred import Deferred
from ..field.engine import Field, solve, solve_field
from ..field.geometry import Shape
from ..field.grid import Grid, rasterize
from ..field.replan import Replanner, goal_reachable, plan_mask
from ..field.sampling import sample_rt
from ..robots import MODELS
from ..sensing import Belief, BeliefDiff, LidarSpec, WorldGeometry, cast
from .context import Context, GridGuidance, Slip, resolve_controller
from .result import RunHistory, SimResult
from .stepper import Stepper

FloatArray = npt.NDArray[np.float64]
BoolGrid = npt.NDArray[np.bool_]


DEFER_REMEDY = True
"""Re-plans leave the flatness remedy pending until guidance is read where it matters
(:mod:`hpfviz.field.deferred`); the run is the same either way, only faster."""


class _SensorSpec(Protocol):
    def to_spec(self) -> LidarSpec: ...


def world_of(scenario: Any) -> WorldGeometry | None:
    """The scenario's true world (``scenario.world_geometry()``), None when it cannot give one."""
    fn = getattr(scenario, "world_geometry", None)
    if fn is None:
        return None
    world = fn()
    return world if isinstance(world, WorldGeometry) else None


def needs_sensed_loop(scenario: Any) -> bool:
    """Whether a run of ``scenario`` (with no field given) must sense or re-plan: it has a sensor or movers."""
    if getattr(scenario, "sensor", None) is not None:
        return True
    obstacles = getattr(scenario, "obstacles", None) or ()
    return any(getattr(o, "motion", None) is not None for o in obstacles)


def _heading(names: tuple[str, ...], x: FloatArray, v: FloatArray) -> float:
    if "theta" in names:
        return float(x[names.index("theta")])
    return math.atan2(float(v[1]), float(v[0])) if float(np.hypot(v[0], v[1])) > 0 else 0.0


def _solve_on(scenario: Any, grid: Grid, mask: BoolGrid, start: tuple[float, float],
              goal: tuple[float, float], radius: float) -> Field:
    spec = getattr(scenario, "field", None)
    return solve(plan_mask(mask, grid, start, goal, radius), grid, start, goal,
                 bc=getattr(spec, "bc", "neumann"), terminal_radius=radius,
                 regions=tuple(getattr(spec, "regions", ()) or ()))


@jit
def _sample_outside(rt: FloatArray, ih: float, touched: BoolGrid, x: float, y: float) -> tuple[float, float, bool]:
    """``(gx, gy, False)``: :func:`~hpfviz.field.sampling.sample_rt` at (x, y) [m], when the cell it
    reads there lies outside ``touched``; ``(0, 0, True)`` when it lies inside."""
    ny, nx = rt.shape[0], rt.shape[1]
    fx, fy = x * ih, y * ih
    fx = 0.0 if not fx > 0.0 else min(fx, float(nx))
    fy = 0.0 if not fy > 0.0 else min(fy, float(ny))
    if touched[min(int(fy), ny - 1), min(int(fx), nx - 1)]:
        return 0.0, 0.0, True
    gx, gy = sample_rt(rt, ih, x, y)
    return gx, gy, False


class DeferredGuidance(GridGuidance):
    """The guidance of a re-planned field whose flatness remedy is pending
    (:class:`hpfviz.field.deferred.Deferred`): the raw field's, until a point falls in a cell the
    remedy may change; then ``complete()`` runs the remedy (and installs the full field's sampler
    in the run) and that point and every later one read the remedied field.  The guidance read
    is the remedied field's at every point."""

    def __init__(self, deferred: Deferred, complete: Callable[[], GridGuidance]):
        super().__init__(deferred.raw)
        assert deferred.touched is not None
        self.touched = deferred.touched
        self._complete = complete
        self._full: GridGuidance | None = None

    def _cell_touched(self, x: float, y: float) -> bool:
        """Whether the cell the sampler reads at (x, y) [m] is one the remedy may change (the
        cell choice of :func:`hpfviz.field.sampling.sample_rt`)."""
        fx, fy = x * self.ih, y * self.ih
        fx = 0.0 if not fx > 0.0 else min(fx, float(self.nx))
        fy = 0.0 if not fy > 0.0 else min(fy, float(self.ny))
        return bool(self.touched[min(int(fy), self.ny - 1), min(int(fx), self.nx - 1)])

    def guidance(self, points: npt.ArrayLike, t: float | None = None, unit: bool = False) -> np.ndarray:
        if self._full is None:
            p = points if isinstance(points, np.ndarray) and points.ndim == 2 else np.atleast_2d(points)
            if len(p) == 1 and not unit:  # the single-robot loop: 4 calls per step
                x, y = float(p[0, 0]), float(p[0, 1])
                gx, gy, inside = _sample_outside(self.d, self.ih, self.touched, x, y)
                if not inside:
                    return np.array([[gx, gy]])
            if not any(self._cell_touched(float(x), float(y)) for x, y in np.asarray(p, dtype=float)[:, :2]):
                return super().guidance(p, t=t, unit=unit)
            self._full = self._complete()
        return self._full.guidance(points, t=t, unit=unit)


class SensedStepper(Stepper):
    """The RK4 loop with scans, belief updates and re-solves before each step (module doc)."""

    def __init__(self, ctx: Context, world: WorldGeometry, static_shapes: list[Shape], replanner: Replanner,
                 lidar: LidarSpec | None = None, belief: Belief | None = None,
                 rng: np.random.Generator | None = None,
                 replan_hz: float | None = None, static_mask: BoolGrid | None = None, inflate: float = 0.0,
                 unreachable_at_start: bool = False, record_every: int = 1,
                 on_step: Callable[[float, np.ndarray, np.ndarray], Any] | None = None):
        self.world = world
        self.static_shapes = list(static_shapes)
        self.replanner = replanner
        self.lidar = lidar
        self.belief = belief
        self.rng = np.random.default_rng(0) if rng is None else rng
        self.replan_hz = replan_hz
        self.static_mask = static_mask
        self.inflate = float(inflate)
        self.replan_times: list[float] = []
        self.resolve_ms: list[float] = []
        self.diffs: list[BeliefDiff] = []
        self._scans = 1 if lidar is not None else 0  # the scan at t = 0 was cast when the first field was solved
        self._next_scan = self._scan_time()
        self._replans_due = 1
        self._grid = replanner.field.grid  # every re-plan solves on it (read once: it may run a pending remedy)
        self._names = tuple(ctx.model.state_names)
        super().__init__(ctx, record_every=record_every, on_step=on_step)
        if unreachable_at_start and not self.done:
            self._cut_off(0.0)

    # -- one act before every step -------------------------------------------------------
    def before_step(self) -> None:
        ctx, t = self.ctx, self.t
        if self.world.movers:
            ctx.shapes = self.static_shapes + [m.shape_at(t + ctx.dt) for m in self.world.movers]
        if self.lidar is not None and self.belief is not None:
            if t >= self._next_scan:
                self._scans += 1
                self._next_scan = self._scan_time()
                scan = cast(self.lidar, self.pose(), self.world, self.rng, t)
                diff = self.belief.update(scan)
                if diff is not None:
                    self.diffs.append(diff)
                    mask = self.belief.blocked()
                    if self.replanner.changed(mask):
                        self._replan(np.asarray(mask, dtype=bool))
        elif self.replan_hz is not None and self.static_mask is not None:
            if t >= self._replans_due / self.replan_hz - 1e-9:
                self._replans_due += 1
                moved = [m.shape_at(t) for m in self.world.movers]
                mask = self.static_mask | rasterize(moved, self._grid, inflate=self.inflate)
                if self.replanner.changed(mask):
                    self._replan(mask)

    def _scan_time(self) -> float:
        """When the next scan is due [s] (a step starting this late casts it)."""
        return self._scans * self.lidar.period - 1e-9 if self.lidar is not None else math.inf

    def pose(self) -> tuple[float, float, float]:
        """The robot's pose (x [m], y [m], heading [rad]) now."""
        x = self.x[0]
        v = self.ctx.velocity(self.x, self._first[0])[0]
        return float(x[0]), float(x[1]), _heading(self._names, x, v)

    def _replan(self, mask: BoolGrid) -> None:
        ctx = self.ctx
        p = self.x[0, :2]
        r = self.replanner.resolve(mask, (float(p[0]), float(p[1])), defer_remedy=DEFER_REMEDY)
        if r.field is None:
            if not self.world.movers:
                self._cut_off(self.t)
            return
        self.replan_times.append(self.t)
        self.resolve_ms.append(r.ms)
        if r.deferred is not None:
            # the raw field's guidance where the remedy changes nothing; the rest point lies in
            # the goal cells, which the remedy leaves alone (hpfviz.field.deferred)
            ctx.field = r.field
            ctx.sampler = DeferredGuidance(r.deferred, self._complete_remedy)
        else:
            self._follow(r.field)
        ctx.taper_goal = np.asarray(r.field.equilibrium, dtype=float)
        self._first = ctx.deriv(self.t, self.x)  # the controller follows the new field from this step on

    def _follow(self, f: Field) -> GridGuidance | None:
        field = as_guidance_field(f)
        self.ctx.field = field
        sampler = GridGuidance(field) if isinstance(field, FaceFluxField) else None
        self.ctx.sampler = field if sampler is None else sampler
        return sampler

    def _complete_remedy(self) -> GridGuidance:
        """Run the pending flatness remedy of the current field and follow the full field."""
        sampler = self._follow(self.replanner.field)
        assert sampler is not None
        return sampler

    def _cut_off(self, t: float) -> None:
        self._finish("unreachable", {"kind": "unreachable", "t": t, "position": self.x[0, :2].tolist()})

    # -- the result ----------------------------------------------------------------------
    def result(self) -> SimResult:
        if isinstance(self.ctx.sampler, DeferredGuidance):  # the metrics read the full field
            self._follow(self.replanner.field)
        res = super().result()
        ms = np.asarray(self.resolve_ms, dtype=float)
        b = self.belief
        metrics = {**res.metrics, "replans": len(self.replan_times),
                   "resolve_ms_median": float(np.median(ms)) if ms.size else None,
                   "resolve_ms_p95": float(np.percentile(ms, 95)) if ms.size else None,
                   "discovered_cells": None if b is None else b.discovered_cells,
                   "unknown_cells_final": None if b is None else b.unknown_cells}
        history = RunHistory(replan_times=tuple(self.replan_times), resolve_ms=tuple(self.resolve_ms),
                             diffs=tuple(self.diffs),
                             belief_shape=None if b is None else (int(b.grid.ny), int(b.grid.nx)))
        return replace(res, metrics=metrics, history=history)  # type: ignore[arg-type]


def sensed_stepper(scenario: Any, controller: str | Controller[Any] = "nadf", params: dict[str, Any] | None = None,
                   duration: float | None = None, dt: float | None = None, record_every: int = 1,
                   on_step: Callable[[float, np.ndarray, np.ndarray], Any] | None = None,
                   slip: Slip | None = None, x0: npt.ArrayLike | None = None, seed: int = 0) -> SensedStepper:
    """A :class:`SensedStepper` for ``scenario`` (it needs ``world_geometry()``,
    ``static_collision_shapes()``, ``static_occupancy()``, ``grid()``, ``terminal_radius()``,
    ``field.inflate`` / ``field.replan_hz`` and an optional ``sensor`` with ``to_spec()``)."""
    world = world_of(scenario)
    if world is None:
        raise UserError("a sensed or moving-world run needs a scenario that gives its world geometry")
    ctrl = resolve_controller(controller, params)
    entry = MODELS.get(ctrl.model)
    if entry is None:
        raise UserError(f"controller {ctrl.name} drives the {ctrl.model} model, which is not available")
    model = entry.for_scenario(scenario) if hasattr(entry, "for_scenario") else entry
    state = np.asarray(model.initial_state(scenario) if x0 is None else x0, dtype=float)
    start = (float(state[0]), float(state[1]))
    goal = (float(scenario.goal[0]), float(scenario.goal[1]))
    grid: Grid = scenario.grid()
    radius = float(scenario.terminal_radius())
    inflate = float(getattr(scenario.field, "inflate", 0.0))
    step = 0.01 if dt is None else float(dt)
    sensor: _SensorSpec | None = getattr(scenario, "sensor", None)
    lidar = belief = static_mask = diff = None
    rng = np.random.default_rng(seed)
    replan_hz: float | None = None
    cut_off = False
    if sensor is not None:
        # the true map is not checked for a path to the goal: discovering that there is none is the run's job
        for label, p in (("start", start), ("goal", goal)):
            for i, shape in enumerate(world.shapes_at(0.0)):
                if bool(shape.contains(np.array(p[0]), np.array(p[1]))):
                    raise UserError(f"{label} {list(p)} lies inside an obstacle (shape {i})")
        lidar = sensor.to_spec()
        try:
            lidar.check_rate(step)
        except ValueError as exc:
            raise UserError(f"sensor.{exc}") from None
        belief = Belief.for_lidar(grid, lidar, inflate, (world.width, world.height))
        names = tuple(model.state_names)
        pose = (start[0], start[1], _heading(names, state, np.zeros(2)))
        diff = belief.update(cast(lidar, pose, world, rng, 0.0))
        mask = np.asarray(belief.blocked(), dtype=bool)
        cut_off = not goal_reachable(plan_mask(mask, grid, start, goal, radius), grid, start, goal, radius)
        field = _solve_on(scenario, grid, np.zeros_like(mask) if cut_off else mask, start, goal, radius)
        # a static world keeps the source at the start (cheaper re-solves); a mover is steered
        # around best from a source at the robot
        replanner = Replanner(field, mask=mask, source="robot" if world.movers else "start")
    else:
        replan_hz = float(getattr(scenario.field, "replan_hz", 5.0))
        if replan_hz * step > 1.0 + 1e-9:
            raise UserError(f"field.replan_hz {replan_hz:g} exceeds the integration rate 1/dt = {1.0 / step:g} Hz")
        field = solve_field(scenario)
        static_mask = np.asarray(scenario.static_occupancy(), dtype=bool)
        replanner = Replanner(field, source="robot")
    ctx = Context(scenario, ctrl, None, field, duration, dt, slip, x0)
    stepper = SensedStepper(ctx, world, scenario.static_collision_shapes(), replanner, lidar, belief, rng,
                            replan_hz, static_mask, inflate, cut_off, record_every, on_step)
    if diff is not None:
        stepper.diffs.append(diff)
    return stepper
