"""Face differences, the kinematic RK2 trace (eq. 2) and flatness statistics.

Conventions (docs/field.md):

* Across a face to a domain neighbour the difference is ``V_nb - V_i``; across a Neumann wall
  it is 0 (insulating); across a Dirichlet wall it is ``1 - V_i`` (the wall value).  With face
  conductances ``c`` (NAHPF) each difference is weighted by ``c``, so the guidance is the
  current density ``-Sigma grad V``; for unit conductance it is exactly ``-grad V``.
* The guidance between faces is the face-flux (RT0) field of :mod:`hpfviz.field.sampling`;
  the exact streamline tracer is :mod:`hpfviz.field.trace`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any, Literal, overload

import numpy as np
import numpy.typing as npt

from ._jit import jit
from ._types import BoolArray, FloatArray, IntArray, PointLike
from .sampling import sample_rt


def unitize(v: FloatArray) -> FloatArray:
    """Row-wise unit vectors of ``v (N, 2)``; 0 where the norm is 0 (or not finite)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(n > 0, v / np.where(n > 0, n, 1.0), 0.0)
    return np.nan_to_num(u)


@dataclass
class TraceBatch:
    """Kinematic traces of many starts.  ``reached (N,)`` bool, ``steps (N,)`` int,
    ``end (N, 2)`` [m] final points, ``entered_obstacle (N,)`` bool (a point of the path lies
    in a blocked cell or outside the world), ``length (N,)`` [m] path lengths."""

    reached: BoolArray
    steps: IntArray
    end: FloatArray
    entered_obstacle: BoolArray
    length: FloatArray



@jit
def _blocked_at(blocked: BoolArray, h: float, x: float, y: float) -> bool:
    ny, nx = blocked.shape
    ix = int(np.floor(x / h))
    iy = int(np.floor(y / h))
    if ix < 0 or iy < 0 or ix >= nx or iy >= ny:
        return True
    inside: bool = blocked[iy, ix]
    return inside


@jit
def _unit(gx: float, gy: float) -> tuple[float, float]:
    n = np.sqrt(gx * gx + gy * gy)
    if not (n > 0.0) or not np.isfinite(n):
        return 0.0, 0.0
    return gx / n, gy / n


@jit
def _trace_kernel(rt: FloatArray, blocked: BoolArray, h: float, starts: FloatArray, goal_x: float, goal_y: float,
                  radius: float, step: float, max_steps: int, path: FloatArray, reached: BoolArray, steps: IntArray,
                  end: FloatArray, entered: BoolArray, length: FloatArray) -> None:
    """Normalised-step RK2 (midpoint) traces; ``path`` (max_steps+1, 2) is filled for start 0
    when it has that many rows (else ignored)."""
    keep = path.shape[0] == max_steps + 1
    ih = 1.0 / h
    for n in range(starts.shape[0]):
        x, y = starts[n, 0], starts[n, 1]
        if keep and n == 0:
            path[0, 0], path[0, 1] = x, y
        entered[n] = _blocked_at(blocked, h, x, y)
        k = 0
        L = 0.0
        done = (x - goal_x) ** 2 + (y - goal_y) ** 2 <= radius * radius
        reached[n] = done
        while not done and k < max_steps:
            ux, uy = _unit(*sample_rt(rt, ih, x, y))
            if ux == 0.0 and uy == 0.0:
                break
            vx, vy = _unit(*sample_rt(rt, ih, x + 0.5 * step * ux, y + 0.5 * step * uy))
            if vx == 0.0 and vy == 0.0:
                vx, vy = ux, uy
            qx, qy = x + step * vx, y + step * vy
            if _blocked_at(blocked, h, qx, qy):
                # slide along the wall: keep the axis component that stays free, else a quarter step
                if abs(vx) > 1e-3 and not _blocked_at(blocked, h, x + step * vx, y):
                    qx, qy = x + step * vx, y
                elif abs(vy) > 1e-3 and not _blocked_at(blocked, h, x, y + step * vy):
                    qx, qy = x, y + step * vy
                elif not _blocked_at(blocked, h, x + 0.25 * step * vx, y + 0.25 * step * vy):
                    qx, qy = x + 0.25 * step * vx, y + 0.25 * step * vy
                else:
                    break
            L += np.sqrt((qx - x) ** 2 + (qy - y) ** 2)
            x, y = qx, qy
            k += 1
            if keep and n == 0:
                path[k, 0], path[k, 1] = x, y
            if _blocked_at(blocked, h, x, y):
                entered[n] = True
            if (x - goal_x) ** 2 + (y - goal_y) ** 2 <= radius * radius:
                reached[n] = True
                done = True
        steps[n] = k
        end[n, 0], end[n, 1] = x, y
        length[n] = L


@overload
def trace_batch(
    rt: npt.ArrayLike, blocked: npt.ArrayLike, h: float, starts: npt.ArrayLike, goal: PointLike, goal_radius: float,
    *, step: float, max_steps: int, keep_path: Literal[False] = False,
) -> TraceBatch: ...
@overload
def trace_batch(
    rt: npt.ArrayLike, blocked: npt.ArrayLike, h: float, starts: npt.ArrayLike, goal: PointLike, goal_radius: float,
    *, step: float, max_steps: int, keep_path: Literal[True],
) -> tuple[TraceBatch, FloatArray]: ...
def trace_batch(
    rt: npt.ArrayLike, blocked: npt.ArrayLike, h: float, starts: npt.ArrayLike, goal: PointLike, goal_radius: float,
    *, step: float, max_steps: int, keep_path: bool = False,
) -> TraceBatch | tuple[TraceBatch, FloatArray]:
    """Integrate ``x' = -grad V / |grad V|`` (eq. 2 with a normalised step) from ``starts (N, 2)``.

    ``rt (ny, nx, 6)`` the face-flux guidance (:mod:`hpfviz.field.sampling`), ``blocked``
    (ny, nx) the cells a trace must not enter.  Midpoint (RK2) steps of length ``step`` [m].  A
    step whose end falls in a blocked cell is replaced by its axis component that stays free
    (sliding along the wall), else a quarter step; a trace that cannot move, or meets
    |grad V| = 0, stops.  Returns a :class:`TraceBatch` (and the path ``(M, 2)`` of the first
    start when ``keep_path``).  The exact alternative is :func:`hpfviz.field.trace.pollock_many`.
    """
    st = np.ascontiguousarray(np.atleast_2d(np.asarray(starts, dtype=float)))
    N = len(st)
    path = np.zeros((max_steps + 1 if keep_path else 0, 2))
    res = TraceBatch(reached=np.zeros(N, dtype=np.bool_), steps=np.zeros(N, dtype=np.int64),
                     end=np.zeros((N, 2)), entered_obstacle=np.zeros(N, dtype=np.bool_), length=np.zeros(N))
    _trace_kernel(np.ascontiguousarray(rt, dtype=float), np.ascontiguousarray(blocked, dtype=np.bool_), float(h), st,
                  float(goal[0]), float(goal[1]), float(goal_radius), float(step), int(max_steps), path, res.reached,
                  res.steps, res.end, res.entered_obstacle, res.length)
    if keep_path:
        return res, path[: res.steps[0] + 1].copy()
    return res


@dataclass(frozen=True)
class FieldStats:
    """Flatness of a solved field (docs/field.md).

    ``min_grad`` [1/m]: min of the raw |grad V| over reachable non-goal cells; ``median_grad``
    [1/m]; ``flat_cells``: reachable non-goal cells whose raw |grad V| h is below round-off
    (``ROUNDOFF`` = 64 eps, V is O(1)) or below 10x the solver's relative residual (noise);
    ``free_cells``: reachable (solved) cells;
    ``unreachable_cells``: free cells not 4-connected to the goal; ``remedy``: the flatness
    remedy used for ``descent``; ``remedy_levels``: nested relative solves it took;
    ``flat_cells_after``: cells whose remedied descent is exactly 0; ``min_descent`` [1/m]:
    min |descent| of the remedied field."""

    min_grad: float
    median_grad: float
    flat_cells: int
    free_cells: int
    unreachable_cells: int
    remedy: str = "none"
    remedy_levels: int = 0
    flat_cells_after: int = 0
    min_descent: float = 0.0


Pending = dict[tuple[str, ...], Callable[[], tuple[Any, ...]]]
"""Fields of a :class:`LazyStats` not computed yet: names -> the function that gives their values."""


class LazyStats(FieldStats):
    """:class:`FieldStats` some of whose fields are computed on first read: ``pending`` maps a
    group of field names to the function that gives their values (a re-plan's field reads neither
    its raw-gradient statistics nor its descent's).  It is a FieldStats in every other respect:
    equal to the FieldStats of the same values, hashed, printed, pickled and copied as one;
    ``dataclasses.replace`` of it reads every field (:func:`replace_stats` keeps the groups it does
    not change pending).  Without ``pending`` the values are given as to FieldStats."""

    def __init__(self, pending: Pending | None = None, **values: Any):
        if not pending:
            super().__init__(**values)
            return
        object.__setattr__(self, "_pending", dict(pending))
        for k, v in values.items():  # the others (the defaults are FieldStats' class attributes)
            object.__setattr__(self, k, v)

    def __getattribute__(self, name: str) -> Any:
        # a pending field is not in the instance dict (those with defaults are class attributes)
        d = object.__getattribute__(self, "__dict__")
        pending: Pending | None = d.get("_pending")
        if pending and name not in d:
            group = next((g for g in pending if name in g), None)
            if group is not None:
                for k, v in zip(group, pending[group](), strict=True):
                    d[k] = v
                del pending[group]
        return object.__getattribute__(self, name)

    def plain(self) -> FieldStats:
        """The same values as a plain :class:`FieldStats` (every field computed)."""
        return FieldStats(**{f.name: getattr(self, f.name) for f in fields(FieldStats)})

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FieldStats):
            return NotImplemented
        return all(getattr(self, f.name) == getattr(other, f.name) for f in fields(FieldStats))

    def __hash__(self) -> int:
        return hash(self.plain())

    def __repr__(self) -> str:
        return repr(self.plain())

    def __reduce__(self) -> tuple[Any, ...]:
        return (FieldStats, tuple(getattr(self, f.name) for f in fields(FieldStats)))


def replace_stats(stats: FieldStats, **changes: Any) -> FieldStats:
    """``dataclasses.replace(stats, **changes)`` that leaves the pending groups of a
    :class:`LazyStats` that ``changes`` does not touch pending."""
    pending = stats.__dict__.get("_pending") if isinstance(stats, LazyStats) else None
    kept = {g: f for g, f in (pending or {}).items() if not any(k in changes for k in g)}
    if not kept:
        return replace(stats, **changes)
    later = {k for g in kept for k in g}
    values = {f.name: getattr(stats, f.name) for f in fields(FieldStats) if f.name not in later | changes.keys()}
    return LazyStats(kept, **{**values, **changes})


ROUNDOFF = 64 * np.finfo(float).eps
"""Relative size of a potential difference below which double precision cannot resolve it."""
