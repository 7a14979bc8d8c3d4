"""Run metrics, defined once here (NOTES section 5) and used by the CLI, the API and the lab.

Notation: x(t) the robot position [m], x_g the goal, d0 = |x(0) − x_g| the initial distance,
ε = 2 % of d0 the settling band, u(t) the control (force [N], velocity [m/s], wheel speeds
[rad/s] or torques [N m] depending on the model), k the integration step (fixed step dt).

=========================  ==============================================================
``reached``                the run ended with status "reached": |x − x_g| ≤ ε and nearly at
                           rest (speed ≤ ``REST_SPEED_MPS``), see :mod:`hpfviz.sim.core`
``collided``               signed clearance to the exact geometry < 0 at some step
``collision_time_s``       time of the first collision, linearly interpolated within the step
``settling_time_s``        the last time |x − x_g| > ε; counts only if the run ends inside ε
                           (at rest, or at the end of the horizon), else None
``overshoot``              after the first entry into the ε-ball, the largest excursion past
                           the goal along the arrival direction ê (unit velocity at entry):
                           max (x − x_g)·ê / d0, ≥ 0; None if the ball is never entered
``min_clearance_m``        minimum signed clearance to obstacles and outer walls over the run
``path_length_m``          Σ |x_{k+1} − x_k|
``final_distance_m``       |x(T) − x_g|
``peak_control``           max_k |u_k| (Euclidean norm of the control vector)
``peak_control_excl``      the same, excluding positions within 0.5 m of the start or the goal
                           (the single-cell singularities make the raw peak grow with resolution)
``control_effort``         ∫ |u|² dt (left Riemann sum over the steps)
``chattering``             total variation of u: Σ_k Σ_i |u_{k+1,i} − u_{k,i}|
``switches_per_s``         sign changes of the control components per second of run
``max_speed_mps``          max |ẋ|
``energy_*``               E(t) = K·V(x) + ½ m |ẋ|² [J] in the raw scaling (K the guidance gain,
                           V the sampled potential).  In the unit scaling the guidance is not
                           the gradient of a potential, so E is the kinetic part ½ m |ẋ|² only
                           (``energy_kind`` says which).  ``energy_max_rise`` is the largest
                           increase max_{s<t} (E(t) − E(s)) (0 for a passive run), also relative
                           to E(0) as ``energy_max_rise_rel``
``max_deviation_m``        largest distance from the robot's positions to the kinematic path
                           (``field.trace(start)``, the holonomic gradient flow); None if the
                           field has no trace
=========================  ==============================================================

Without a goal (the road field) the goal metrics are None; a field may contribute its own
definitions through ``field.extra_metrics(result) -> dict``, merged into the metrics.
"""

from __future__ import annotations

import math

import numpy as np

EXCLUDE_RADIUS_M = 0.5
"""Radius [m] around start and goal excluded from ``peak_control_excl`` (NOTES section 5)."""

SETTLING_FRACTION = 0.02
"""ε = 2 % of the start–goal distance (NOTES section 5)."""

METRIC_NAMES = (
    "reached", "collided", "collision_time_s", "settling_time_s", "overshoot", "min_clearance_m",
    "path_length_m", "final_distance_m", "peak_control", "peak_control_excl", "control_effort",
    "chattering", "switches_per_s", "max_speed_mps", "energy_kind", "energy_initial", "energy_final",
    "energy_max_rise", "energy_max_rise_rel", "max_deviation_m", "duration_s", "steps",
)


class MetricsAccumulator:
    """Online accumulation over the integration steps, independent of the recording stride."""

    def __init__(self, start: np.ndarray, goal: np.ndarray | None):
        self.start = np.asarray(start, dtype=float)
        self.goal = None if goal is None else np.asarray(goal, dtype=float)
        self.d0 = None if self.goal is None else float(np.hypot(*(self.start - self.goal)))
        self.eps = None if self.d0 is None else SETTLING_FRACTION * self.d0
        self.path = 0.0
        self.peak = 0.0
        self.peak_excl = 0.0
        self.effort = 0.0
        self.tv = 0.0
        self.switches = 0
        self.max_speed = 0.0
        self.min_clear = math.inf
        self.last_outside = 0.0
        self.entered_at = None
        self.arrival_dir = None
        self.overshoot = None
        self.prev_u = None
        self.steps = 0

    def step(self, t: float, dt: float, p0: np.ndarray, p1: np.ndarray, v0: np.ndarray, u: np.ndarray,
             clearance: float, t1: float) -> None:
        """Account for one step from time t (position p0, velocity v0, control u) to t1 (p1)."""
        self.steps += 1
        self.path += float(np.hypot(*(p1 - p0)))
        un = float(np.sqrt(np.dot(u, u)))
        self.peak = max(self.peak, un)
        near = np.hypot(*(p0 - self.start)) < EXCLUDE_RADIUS_M
        if self.goal is not None:
            near = near or np.hypot(*(p0 - self.goal)) < EXCLUDE_RADIUS_M
        if not near:
            self.peak_excl = max(self.peak_excl, un)
        self.effort += un * un * (t1 - t)
        if self.prev_u is not None:
            self.tv += float(np.abs(u - self.prev_u).sum())
            self.switches += int(np.count_nonzero(np.sign(u) * np.sign(self.prev_u) < 0))
        self.prev_u = np.array(u, dtype=float)
        self.max_speed = max(self.max_speed, float(np.hypot(*v0)))
        self.min_clear = min(self.min_clear, clearance)
        if self.goal is not None:
            r = p1 - self.goal
            d = float(np.hypot(*r))
            if d > self.eps:
                self.last_outside = t1
            if self.entered_at is None and d <= self.eps:
                self.entered_at = t1
                step = p1 - p0
                n = np.hypot(*step)
                self.arrival_dir = step / n if n > 0 else None
                self.overshoot = 0.0
            if self.arrival_dir is not None:
                self.overshoot = max(self.overshoot, float(r @ self.arrival_dir) / self.d0)

    def finish(self, status: str, t_end: float, p_end: np.ndarray, collision_time: float | None,
               energy: np.ndarray | None, energy_kind: str | None, deviation: float | None) -> dict:
        final_d = None if self.goal is None else float(np.hypot(*(p_end - self.goal)))
        settling = None
        if self.goal is not None and status != "collided" and final_d <= self.eps:
            settling = self.last_outside
        e = {"energy_kind": energy_kind, "energy_initial": None, "energy_final": None,
             "energy_max_rise": None, "energy_max_rise_rel": None}
        if energy is not None and len(energy):
            rise = float(np.max(energy - np.minimum.accumulate(energy)))
            e.update(energy_initial=float(energy[0]), energy_final=float(energy[-1]), energy_max_rise=rise,
                     energy_max_rise_rel=rise / abs(float(energy[0])) if energy[0] else None)
        return {
            "reached": status == "reached",
            "collided": status == "collided",
            "collision_time_s": collision_time,
            "settling_time_s": settling,
            "overshoot": self.overshoot,
            "min_clearance_m": self.min_clear if math.isfinite(self.min_clear) else None,
            "path_length_m": self.path,
            "final_distance_m": final_d,
            "peak_control": self.peak,
            "peak_control_excl": self.peak_excl,
            "control_effort": self.effort,
            "chattering": self.tv,
            "switches_per_s": self.switches / t_end if t_end > 0 else 0.0,
            "max_speed_mps": self.max_speed,
            **e,
            "max_deviation_m": deviation,
            "duration_s": t_end,
            "steps": self.steps,
        }


def polyline_distance(points: np.ndarray, path: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """Distance [m] from each of ``points`` (N, 2) to the polyline ``path`` (M, 2)."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    path = np.atleast_2d(np.asarray(path, dtype=float))
    if len(path) == 1:
        return np.hypot(*(pts - path[0]).T)
    a, b = path[:-1], path[1:]
    ab = b - a
    den = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    out = np.empty(len(pts))
    for i in range(0, len(pts), chunk):
        p = pts[i:i + chunk, None, :]
        s = np.clip(np.einsum("nmj,mj->nm", p - a, ab) / den, 0.0, 1.0)
        q = a + s[..., None] * ab
        out[i:i + chunk] = np.sqrt(((p - q) ** 2).sum(-1)).min(axis=1)
    return out


def max_deviation(positions: np.ndarray, path: np.ndarray | None) -> float | None:
    """Largest distance [m] from ``positions`` (T, 2) to the kinematic path (M, 2)."""
    if path is None or len(path) == 0 or len(positions) == 0:
        return None
    return float(polyline_distance(positions, path).max())
