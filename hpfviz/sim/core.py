"""Simulating one robot: fixed-step RK4 (default, deterministic, streamable) or adaptive scipy.

``simulate(scenario, controller="nadf", params=None, ...)`` returns a :class:`SimResult`.
``stepper(...)`` returns a :class:`Stepper` the live lab advances N steps at a time.

At every step the simulator samples the field's guidance at the robot position, scales it
(:func:`hpfviz.control.scaled_guidance`, NOTES section 2), asks the controller for a control,
optionally applies the wheel-slip hook of the robot model, and integrates the model's
``rhs`` with the control re-evaluated at every RK4 stage (continuous feedback).

Events, checked after every step:

- **collided**: signed clearance of the position to the exact obstacle geometry and the
  outer walls (``hpfviz.field.geometry.signed_clearance``) < 0.  Terminal; its time is
  interpolated linearly within the step and the last state is the interpolated contact
  point.  A status, never an exception.
- **reached**: within ε = 2 % of the start–goal distance of the goal *and* nearly at rest
  (speed ≤ ``REST_SPEED_MPS`` = 0.02 m/s), so a robot passing through the goal at speed is not
  stopped early and ``settling_time_s`` is final.  Terminal.  Never declared without a goal
  (``field.goal is None``, e.g. the road field).
- **timeout**: the horizon ``duration`` is over.
- **stalled** (informational, not terminal): speed below 1 mm/s for 2 s away from the goal,
  e.g. the classic APF in a local minimum.

Defaults: ``dt = 0.01 s`` (NOTES section 6), ``duration = 600 s`` (long enough for the slow
linear-damping runs of the reference room; a run stops earlier when it reaches the goal).
Caps from :mod:`hpfviz.limits`: ``MAX_DURATION_S`` and ``MAX_STEPS`` (duration / dt).
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from .. import limits
from ..control.base import Controller, make_controller, scaled_guidance
from ..errors import UserError
from ..field.geometry import Circle, Rect, signed_clearance
from ..robots import MODELS
from .metrics import SETTLING_FRACTION, MetricsAccumulator, max_deviation
from .result import SimResult

DEFAULT_DT_S = 0.01
DEFAULT_DURATION_S = 600.0
REST_SPEED_MPS = 0.02
STALL_SPEED_MPS = 1e-3
STALL_TIME_S = 2.0
METHODS = ("rk4", "scipy")


# ----------------------------------------------------------------------------- context
def resolve_controller(controller: str | Controller, params: dict | None = None) -> Controller:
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
    steps = int(math.ceil(duration / dt - 1e-9))
    if steps > limits.MAX_STEPS:
        raise UserError(f"duration / dt = {steps} steps exceeds the cap MAX_STEPS = {limits.MAX_STEPS} "
                        "(raise dt, shorten the duration, or set HPFVIZ_MAX_STEPS)")
    return steps


def check_slip(slip: dict | None, model) -> dict | None:
    if slip is None:
        return None
    if not isinstance(slip, dict) or set(slip) - {"wheel", "t0", "t1"} or not {"wheel", "t0", "t1"} <= set(slip):
        raise UserError('slip must be {"wheel": "right"|"left", "t0": s, "t1": s}')
    if slip["wheel"] not in ("right", "left"):
        raise UserError(f"slip.wheel must be 'right' or 'left', got {slip['wheel']!r}")
    t0, t1 = slip["t0"], slip["t1"]
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (t0, t1)) or not 0 <= t0 <= t1:
        raise UserError(f"slip window needs 0 <= t0 <= t1 [s], got t0={t0!r}, t1={t1!r}")
    if not hasattr(model, "apply_slip"):
        raise UserError(f"wheel slip applies to the diff-drive models only, not to {model.name}")
    return dict(slip)


def sample_potential(field, points: np.ndarray) -> np.ndarray | None:
    """V (N,) at ``points`` (N, 2): ``field.potential_at`` if present, else bilinear between cell
    centres of ``field.potential`` (ny, nx); None for a field without a potential."""
    fn = getattr(field, "potential_at", None)
    if callable(fn):
        return np.asarray(fn(points), dtype=float)
    pot = getattr(field, "potential", None)
    grid = getattr(field, "grid", None)
    if pot is None or grid is None or callable(pot):
        return None
    pot = np.asarray(pot, dtype=float)
    h = grid.resolution
    fx = np.clip(points[:, 0] / h - 0.5, 0, grid.nx - 1)
    fy = np.clip(points[:, 1] / h - 0.5, 0, grid.ny - 1)
    ix = np.minimum(fx.astype(int), grid.nx - 2)
    iy = np.minimum(fy.astype(int), grid.ny - 2)
    ax, ay = fx - ix, fy - iy
    vals = np.stack([pot[iy, ix], pot[iy, ix + 1], pot[iy + 1, ix], pot[iy + 1, ix + 1]], axis=1)
    w = np.stack([(1 - ax) * (1 - ay), ax * (1 - ay), (1 - ax) * ay, ax * ay], axis=1)
    ok = np.isfinite(vals)  # V is NaN off the free cells: average the free corners only
    w = np.where(ok, w, 0.0)
    den = w.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (w * np.nan_to_num(vals)).sum(axis=1) / den, np.nan)


class GridGuidance:
    """Lean bilinear sampler of a grid field's ``descent (ny, nx, 2)`` array, identical to
    ``Field.guidance`` (cell-centred bilinear, clamped outside) but without its per-call
    overhead: the single-robot loop calls it 4 times per RK4 step."""

    def __init__(self, field):
        self.field = field
        self.d = np.ascontiguousarray(np.nan_to_num(np.asarray(field.descent, dtype=float)))
        self.h = float(field.grid.resolution)
        self.ny, self.nx = self.d.shape[:2]
        self.goal = field.goal

    def guidance(self, points, t=None, unit=False):
        p = np.atleast_2d(points)
        if len(p) != 1 or unit or self.nx < 2 or self.ny < 2:
            return self.field.guidance(p, t=t, unit=unit)
        fx = min(max(float(p[0, 0]) / self.h - 0.5, 0.0), self.nx - 1.0)
        fy = min(max(float(p[0, 1]) / self.h - 0.5, 0.0), self.ny - 1.0)
        if fx != fx or fy != fy:
            return self.field.guidance(p, t=t, unit=unit)
        i0 = min(int(fx), self.nx - 2)
        j0 = min(int(fy), self.ny - 2)
        tx, ty = fx - i0, fy - j0
        blk = self.d[j0:j0 + 2, i0:i0 + 2]
        w = np.array([[(1 - tx) * (1 - ty), tx * (1 - ty)], [(1 - tx) * ty, tx * ty]])
        return (blk * w[..., None]).sum(axis=(0, 1))[None, :]


class Context:
    """Everything one run needs, prepared once: field, controller, model, geometry, goal."""

    def __init__(self, scenario, controller: str | Controller = "nadf", params: dict | None = None, field=None,
                 duration: float | None = None, dt: float | None = None, slip: dict | None = None,
                 x0: np.ndarray | None = None):
        self.scenario = scenario
        self.controller = resolve_controller(controller, params)
        if field is None:
            from ..field.analytic import field_for

            field = field_for(scenario)
        if field is None:
            from ..field import solve_field  # solve_field runs scenario.check_layout()

            field = solve_field(scenario)
        self.field = field
        self.analytic = getattr(field, "grid", None) is None
        self.sampler = GridGuidance(field) if hasattr(field, "descent") and not self.analytic else field
        entry = MODELS.get(self.controller.model)
        if entry is None:
            raise UserError(f"controller {self.controller.name} drives the {self.controller.model} model, "
                            f"which is not available; models: {', '.join(sorted(MODELS))}")
        self.model = entry.for_scenario(scenario) if hasattr(entry, "for_scenario") else entry
        robot_kind = getattr(getattr(scenario, "robot", None), "kind", None)
        if robot_kind is not None and robot_kind != self.controller.robot:
            raise UserError(f"controller {self.controller.name} is for a {self.controller.robot} robot, "
                            f"but the scenario's robot is {robot_kind!r}")
        self.duration = float(DEFAULT_DURATION_S if duration is None else duration)
        self.dt = float(DEFAULT_DT_S if dt is None else dt)
        self.steps = check_timing(self.duration, self.dt)
        self.slip = check_slip(slip, self.model)
        goal = getattr(field, "goal", None) if hasattr(field, "goal") else getattr(scenario, "goal", None)
        self.goal = None if goal is None else np.asarray(goal, dtype=float)
        # an analytic field (the road) has no walls: the world border is not an obstacle there
        world = None if self.analytic else getattr(scenario, "world", None)
        self.shapes = scenario.shapes() if hasattr(scenario, "shapes") else []
        self.width = getattr(world, "width", math.inf) if world is not None else math.inf
        self.height = getattr(world, "height", math.inf) if world is not None else math.inf
        self.x0 = (np.asarray(self.model.initial_state(scenario), dtype=float) if x0 is None
                   else np.asarray(x0, dtype=float))
        self.start = self.x0[:2].copy()
        self.eps = None if self.goal is None else SETTLING_FRACTION * float(np.hypot(*(self.start - self.goal)))
        self.controller.bind({"scenario": scenario, "field": field, "shapes": self.shapes, "width": self.width,
                              "height": self.height, "goal": self.goal, "model": self.model})

    # -- the closed loop --------------------------------------------------------------
    def control(self, t: float, state: np.ndarray) -> np.ndarray:
        """Control (N, m) at time t [s] for states (N, n)."""
        pos = self.model.position(state)
        ug = scaled_guidance(self.sampler, pos, t, self.controller.p, self.goal)
        u = self.controller(t, state, ug)
        if self.slip is not None:
            u = self.model.apply_slip(u, t, self.slip)
        return u

    def deriv(self, t: float, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = self.control(t, state)
        return self.model.rhs(state, u), u

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Signed clearance (N,) [m] of ``points`` (N, 2) to the exact geometry (< 0: collision)."""
        if len(points) == 1 and math.isfinite(self.width):
            return np.array([self._clearance1(float(points[0, 0]), float(points[0, 1]))])
        if not self.shapes and not math.isfinite(self.width):
            return np.full(len(points), math.inf)
        if not math.isfinite(self.width):  # shapes only (analytic field)
            return np.min([s.signed_distance(points) for s in self.shapes], axis=0)
        return signed_clearance(points, self.shapes, self.width, self.height)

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

    def velocity(self, state: np.ndarray, dstate: np.ndarray) -> np.ndarray:
        v = self.model.velocity(state)
        return dstate[:, 0:2] if v is None else v

    def energy(self, states: np.ndarray, velocities: np.ndarray) -> tuple[np.ndarray | None, str | None]:
        """E series (T,) [J] and its kind (see :mod:`hpfviz.sim.metrics`)."""
        mass = float(getattr(getattr(self.model, "params", None), "mass", 1.0))
        kin = 0.5 * mass * (velocities**2).sum(axis=1)
        if self.controller.model == "point-kinematic":
            kin = np.zeros(len(states))  # massless: the velocity is commanded, not stored
        p = self.controller.p
        if p.scaling == "raw":
            V = sample_potential(self.field, states[:, 0:2])
            if V is not None:
                return p.K * V + kin, "K*V + kinetic"
        return kin, "kinetic"


def rk4_step(ctx: Context, t: float, x: np.ndarray, dt: float, first=None):
    """One classical RK4 step; returns (x_new, k1, u1) with u1 the control at (t, x).
    ``first`` = (k1, u1) already evaluated at (t, x), if known."""
    k1, u1 = ctx.deriv(t, x) if first is None else first
    k2, _ = ctx.deriv(t + 0.5 * dt, x + 0.5 * dt * k1)
    k3, _ = ctx.deriv(t + 0.5 * dt, x + 0.5 * dt * k2)
    k4, _ = ctx.deriv(t + dt, x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4), k1, u1


# ----------------------------------------------------------------------------- stepper
class Stepper:
    """A fixed-step RK4 run that can be advanced a few steps at a time (the live lab).

    ``advance(n)`` integrates up to n steps and returns how many were done; ``done`` tells
    when a terminal event happened; ``result()`` assembles the :class:`SimResult` so far.
    Iterating yields ``(t, state (n,), control (m,))`` after every step.
    """

    def __init__(self, ctx: Context, record_every: int = 1,
                 on_step: Callable[[float, np.ndarray, np.ndarray], Any] | None = None):
        if not isinstance(record_every, int) or record_every < 1:
            raise UserError(f"record_every must be an integer >= 1, got {record_every!r}")
        self.ctx = ctx
        self.record_every = record_every
        self.on_step = on_step
        self.t = 0.0
        self.k = 0
        self.x = ctx.x0[None, :].copy()
        self.status = "timeout"
        self.done = False
        self.events: list[dict] = []
        self.collision_time = None
        self._still_since = None
        self.acc = MetricsAccumulator(ctx.start, ctx.goal)
        c0 = float(ctx.clearance(self.x[:, 0:2])[0])
        self.acc.min_clear = c0
        self._c = c0
        k1, u1 = ctx.deriv(0.0, self.x)
        self._first = (k1, u1)
        self._ts, self._xs, self._us, self._vs, self._cs = [0.0], [self.x[0].copy()], [u1[0].copy()], \
            [ctx.velocity(self.x, k1)[0].copy()], [c0]
        if c0 < 0:
            self._finish("collided", {"kind": "collided", "t": 0.0, "position": self.x[0, :2].tolist(),
                                      "clearance_m": c0})
            self.collision_time = 0.0

    def _record(self, t, x, u, v, c):
        self._ts.append(t)
        self._xs.append(x.copy())
        self._us.append(u.copy())
        self._vs.append(v.copy())
        self._cs.append(c)

    def _finish(self, status: str, event: dict) -> None:
        self.status = status
        self.events.append(event)
        self.done = True

    def advance(self, n: int = 1) -> int:
        ctx = self.ctx
        done_steps = 0
        while done_steps < n and not self.done:
            t, x, dt = self.t, self.x, ctx.dt
            dt = min(dt, ctx.duration - t) if ctx.duration - t > 1e-12 else dt
            x1, k1, u1 = rk4_step(ctx, t, x, dt, self._first)
            t1 = t + dt
            v0 = ctx.velocity(x, k1)
            p0, p1 = x[0, :2], x1[0, :2]
            c1 = float(ctx.clearance(x1[:, 0:2])[0])
            collided = c1 < 0 or not np.all(np.isfinite(x1))
            if collided and np.all(np.isfinite(x1)):
                s = self._c / (self._c - c1) if self._c > c1 else 1.0
                t1 = t + s * dt
                x1 = x + s * (x1 - x)
                p1 = x1[0, :2]
            self.acc.step(t, t1 - t, p0, p1, v0[0], u1[0], min(c1, self._c), t1)
            self.t, self.x, self._c, self.k = t1, x1, c1, self.k + 1
            done_steps += 1
            k1n, u1n = ctx.deriv(t1, x1) if not collided else (k1, u1)
            self._first = (k1n, u1n)
            v1 = ctx.velocity(x1, k1n)[0]
            last = False
            if collided:
                self.collision_time = t1
                self._finish("collided", {"kind": "collided", "t": t1, "position": p1.tolist(), "clearance_m": c1})
                last = True
            elif ctx.goal is not None:
                d = float(np.hypot(*(p1 - ctx.goal)))
                speed = float(np.hypot(*v1))
                if d <= ctx.eps and speed <= REST_SPEED_MPS:
                    self._finish("reached", {"kind": "reached", "t": t1, "distance_m": d, "speed_mps": speed})
                    last = True
                elif speed < STALL_SPEED_MPS:
                    if self._still_since is None:
                        self._still_since = t1
                    elif t1 - self._still_since >= STALL_TIME_S and not any(e["kind"] == "stalled" for e in self.events):
                        self.events.append({"kind": "stalled", "t": self._still_since, "position": p1.tolist(),
                                            "distance_m": d})
                else:
                    self._still_since = None
            if not last and t1 >= ctx.duration - 1e-9:
                self._finish("timeout", {"kind": "timeout", "t": t1})
                last = True
            if last or self.k % self.record_every == 0:
                self._record(t1, x1[0], u1n[0], v1, c1)
            if self.on_step is not None and self.on_step(t1, x1[0], u1n[0]) is False and not self.done:
                self._finish("timeout", {"kind": "stopped", "t": t1})
                if self.k % self.record_every:
                    self._record(t1, x1[0], u1n[0], v1, c1)
        return done_steps

    def __iter__(self):
        while not self.done:
            if self.advance(1):
                yield self.t, self.x[0].copy(), self._us[-1].copy()

    def run(self) -> SimResult:
        while not self.done:
            self.advance(10_000)
        return self.result()

    def result(self) -> SimResult:
        return _assemble(self.ctx, np.array(self._ts), np.array(self._xs), np.array(self._us), np.array(self._vs),
                         np.array(self._cs), self.status if self.done else "timeout", list(self.events),
                         self.acc, self.collision_time, "rk4")


def _assemble(ctx: Context, t, xs, us, vs, cs, status, events, acc, collision_time, method) -> SimResult:
    energy, kind = ctx.energy(xs, vs)
    trace = getattr(ctx.field, "trace", None)
    deviation = None
    if callable(trace) and ctx.goal is not None:
        try:
            path = np.asarray(trace(tuple(ctx.start)))
        except Exception:  # a field whose trace cannot start here (e.g. a blocked start)
            path = None
        deviation = max_deviation(xs[:, 0:2], path)
    metrics = acc.finish(status, float(t[-1]), xs[-1, 0:2], collision_time, energy, kind, deviation)
    res = SimResult(t=t, states=xs, controls=us, status=status, events=events, metrics=metrics,
                    controller=ctx.controller.name, params=ctx.controller.params,
                    state_names=tuple(ctx.model.state_names), control_names=tuple(ctx.model.control_names),
                    model=ctx.controller.model, dt=ctx.dt, method=method, energy=energy, clearance=cs)
    extra = getattr(ctx.field, "extra_metrics", None)
    if callable(extra):
        res.metrics.update(extra(res))
    return res


# ------------------------------------------------------------------------- adaptive scipy
def _simulate_scipy(ctx: Context) -> SimResult:
    from scipy.integrate import solve_ivp

    n = len(ctx.x0)

    def f(t, y):
        return ctx.deriv(t, y.reshape(1, n))[0][0]

    def hit(t, y):
        return float(ctx.clearance(y[None, :2])[0])

    hit.terminal, hit.direction = True, -1

    def arrive(t, y):
        if ctx.goal is None:
            return 1.0
        k, _ = ctx.deriv(t, y.reshape(1, n))
        v = ctx.velocity(y.reshape(1, n), k)[0]
        return max(float(np.hypot(*(y[:2] - ctx.goal))) - ctx.eps, float(np.hypot(*v)) - REST_SPEED_MPS)

    arrive.terminal, arrive.direction = True, -1
    t_eval = np.append(np.arange(0.0, ctx.duration, ctx.dt), ctx.duration)
    sol = solve_ivp(f, (0.0, ctx.duration), ctx.x0, method="RK45", t_eval=t_eval, events=[hit, arrive],
                    rtol=1e-6, atol=1e-9)
    ts, xs = list(sol.t), list(sol.y.T)
    status, events, tc = "timeout", [], None
    if sol.t_events[0].size:
        tc = float(sol.t_events[0][0])
        status = "collided"
        events.append({"kind": "collided", "t": tc, "position": sol.y_events[0][0][:2].tolist(), "clearance_m": 0.0})
    elif sol.t_events[1].size:
        status = "reached"
        te = float(sol.t_events[1][0])
        events.append({"kind": "reached", "t": te,
                       "distance_m": float(np.hypot(*(sol.y_events[1][0][:2] - ctx.goal)))})
    else:
        events.append({"kind": "timeout", "t": float(sol.t[-1]) if len(sol.t) else 0.0})
    if status != "timeout":
        ts.append(float(events[0]["t"]))
        xs.append(sol.y_events[0 if status == "collided" else 1][0])
    t = np.array(ts)
    X = np.array(xs)
    us, vs = [], []
    for ti, xi in zip(t, X):
        k, u = ctx.deriv(float(ti), xi[None, :])
        us.append(u[0])
        vs.append(ctx.velocity(xi[None, :], k)[0])
    us, vs = np.array(us), np.array(vs)
    cs = ctx.clearance(X[:, :2])
    acc = MetricsAccumulator(ctx.start, ctx.goal)
    acc.min_clear = float(cs[0])
    for i in range(len(t) - 1):
        acc.step(t[i], t[i + 1] - t[i], X[i, :2], X[i + 1, :2], vs[i], us[i], float(min(cs[i], cs[i + 1])), t[i + 1])
    return _assemble(ctx, t, X, us, vs, cs, status, events, acc, tc, "scipy")


# ----------------------------------------------------------------------------- public API
def stepper(scenario, controller: str | Controller = "nadf", params: dict | None = None, field=None,
            duration: float | None = None, dt: float | None = None, record_every: int = 1,
            on_step=None, slip: dict | None = None, x0=None) -> Stepper:
    """A :class:`Stepper` (fixed-step RK4) for the live lab; same arguments as :func:`simulate`."""
    ctx = Context(scenario, controller, params, field, duration, dt, slip, x0)
    return Stepper(ctx, record_every=record_every, on_step=on_step)


def simulate(scenario, controller: str | Controller = "nadf", params: dict | None = None, field=None,
             duration: float | None = None, dt: float | None = None, method: str = "rk4", record_every: int = 1,
             on_step=None, slip: dict | None = None, x0=None) -> SimResult:
    """Simulate one robot on ``scenario`` and return a :class:`SimResult`.

    scenario   duck-typed: ``start``, ``goal``, ``robot`` (kind, mass, ...), ``shapes()``,
               ``world`` (width, height [m]); solved with ``hpfviz.field.solve_field`` unless
               ``field`` (anything with ``guidance(points, t=None, unit=False)``) is given.
    controller a registered name (``hpfviz.control.controller_names()``) or an instance;
               ``params`` its parameters (dict; UserError on unknown keys or bad values).
    duration   horizon [s] (default 600 s), ``dt`` step [s] (default 0.01 s); capped by
               ``MAX_DURATION_S`` and ``MAX_STEPS``.
    method     ``"rk4"`` fixed step (deterministic, streamable) or ``"scipy"`` (adaptive RK45
               with terminal events for collision and arrival; sampled every dt).
    record_every  keep every k-th step in the series (metrics are accumulated every step).
    on_step    ``f(t, state (n,), control (m,))`` called after every RK4 step; return False to stop.
    slip       ``{"wheel": "right"|"left", "t0": s, "t1": s}``: that wheel transmits nothing in
               the window (diff-drive models only).
    x0         initial state (n,) overriding the scenario's start at rest.
    """
    if method not in METHODS:
        raise UserError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    ctx = Context(scenario, controller, params, field, duration, dt, slip, x0)
    if method == "scipy":
        if on_step is not None:
            raise UserError("on_step needs the fixed-step method rk4")
        return _simulate_scipy(ctx)
    return Stepper(ctx, record_every=record_every, on_step=on_step).run()
