"""The flatness remedy on first use: a re-planned field whose nested solves wait until guidance
is read where they would change it.

A re-plan solves the field from the robot's position, so the robot starts every new field where
it is steepest; the flatness remedy (:mod:`hpfviz.field.flatness`) only changes the faces of
cells whose potential is flat to ``THETA``: dead ends, side rooms, and, when the robot is near
the goal, most of the rest of the world.  Until the next re-plan (a tenth of a second later at
10 Hz) the robot rarely reads any of them, yet their nested solves are most of a re-solve's cost.

:func:`defer` takes a field solved with ``flatness="none"`` and returns a :class:`Deferred`:
the raw field, the cells whose guidance the remedy may change (``touched``), and
:meth:`Deferred.apply`, which runs the remedy and returns the field that a solve with
``flatness="relative"`` returns (the same faces, descent and stats, bit for bit; only the solve
time differs).  Guidance read outside ``touched`` is the same in both fields, so a reader that
checks ``touched`` first and calls :meth:`Deferred.apply` when it would read inside gets exactly
the remedied guidance (:class:`hpfviz.sim.sensed.DeferredGuidance`).

Which cells the remedy can change: the faces that touch an unresolved cell (every nested level
lies inside the first level's unresolved set), hence the per-cell face values of those cells and
of their face neighbours; and, through the push-out values of cells off the domain, the cells
around those.  ``touched`` is the unresolved set grown by ``MARGIN`` cells in every direction
(8-connected), one more than that reach.  When it meets the start or goal cells (whose values
and launch vector mix several faces, and the goal's rest point), :func:`defer` applies the
remedy at once.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from ._jit import jit
from ._types import BoolArray
from .engine import Field, guidance_faces
from .flatness import RemedyCache, relative_faces, unresolved_cells
from .guidance import replace_stats
from .sampling import face_flux

U8Array = npt.NDArray[np.uint8]

MARGIN = 3
"""Cells [count] added around the unresolved set: two reach the remedy's effect, one is spare."""


def unresolved(field: Field) -> BoolArray:
    """The cells the flatness remedy re-solves at its first level (bool (ny, nx)): domain cells,
    not held, with every face difference below ``THETA`` of the potential's range."""
    prob = field.problem
    assert prob is not None, "the flatness remedy needs the field's problem"
    # the test reads the potential only on the domain, where it is the solution (NaN elsewhere)
    return unresolved_cells(field.potential, prob.domain, prob.cx, prob.cy, prob.wall_c, prob.wall_value, 1.0,
                            prob.fixed & prob.domain)


@jit
def _dilate(D: U8Array, r: int, tmp: U8Array, out: U8Array) -> None:
    """``out`` = ``D`` (0/1) grown by ``r`` cells in every direction (8-connected: the
    (2r+1)^2 square around each set cell, clipped to the grid); ``tmp`` scratch.  Separable:
    along each row a cell is set when the nearest set cell before or after it is at most ``r``
    away; then along the columns by a running count per column of the set cells in the window of
    2r+1 rows, updated row by row.  ``O(ny nx)`` whatever ``D`` holds."""
    ny, nx = D.shape
    far = nx + r + 1
    for j in range(ny):
        last = -far
        for i in range(nx):
            if D[j, i]:
                last = i
            tmp[j, i] = i - last <= r
        last = far
        for i in range(nx - 1, -1, -1):
            if D[j, i]:
                last = i
            if last - i <= r:
                tmp[j, i] = 1
    count = np.zeros(nx, dtype=np.int32)  # set cells of tmp in rows [j - r, j + r]
    for j in range(min(r, ny)):
        for i in range(nx):
            count[i] += tmp[j, i]
    for j in range(ny):
        if j + r < ny:
            for i in range(nx):
                count[i] += tmp[j + r, i]
        if j - r - 1 >= 0:
            for i in range(nx):
                count[i] -= tmp[j - r - 1, i]
        for i in range(nx):
            out[j, i] = count[i] > 0


def grown(D: BoolArray, r: int) -> BoolArray:
    """``D (ny, nx)`` bool grown by ``r`` cells in every direction: ``maximum_filter(D, size=2r+1)``
    with ``False`` outside the grid, in two compiled passes."""
    D = np.ascontiguousarray(D, dtype=np.bool_)
    out = np.empty(D.shape, dtype=np.bool_)
    _dilate(D.view(np.uint8), int(r), np.empty(D.shape, dtype=np.uint8), out.view(np.uint8))
    return out


def remedied(raw: Field, cache: RemedyCache | None = None) -> Field:
    """The field a ``flatness="relative"`` solve gives, from the same solve with ``flatness="none"``;
    ``cache`` the remedy's factors (:class:`~hpfviz.field.flatness.RemedyCache`: exact, so the
    result does not depend on it)."""
    t0 = time.perf_counter()
    prob = raw.problem
    assert prob is not None, "the flatness remedy needs the field's problem"
    h = raw.grid.resolution
    Fx0, Fy0 = face_flux(raw.potential, prob.domain, prob.cx, prob.cy, h, prob.wall_c, prob.wall_value)
    Fx, Fy, levels = relative_faces(prob, raw.potential, Fx0, Fy0, method="auto", cache=cache)
    # without a nested level the faces can still change: an exactly constant region gets its escape flow
    if levels == 0 and np.array_equal(Fx, Fx0) and np.array_equal(Fy, Fy0):
        return raw
    faces, descent, min_descent, zero_descent = guidance_faces(prob, Fx, Fy, raw.start_cells, raw.goal_cells,
                                                               raw.goal)
    stats = replace_stats(raw.stats, remedy="relative" if levels > 0 else "none", remedy_levels=levels,
                          flat_cells_after=zero_descent,
                          min_descent=min_descent)
    info = replace(raw.info, solve_s=raw.info.solve_s + time.perf_counter() - t0)
    kept = {k: v for k, v in raw._cache.items() if k == "terminal_solver"}
    return replace(raw, faces=faces, descent=descent, stats=stats, info=info, _cache=kept)


@dataclass
class Deferred:
    """A raw field and its pending flatness remedy (module doc).  ``touched`` None: nothing to
    remedy, ``raw`` is final."""

    raw: Field
    touched: BoolArray | None
    cache: RemedyCache | None = None
    _full: Field | None = None

    @property
    def pending(self) -> bool:
        return self._full is None and self.touched is not None

    def apply(self) -> Field:
        """The remedied field (computed once)."""
        if self.touched is None:
            return self.raw
        if self._full is None:
            self._full = remedied(self.raw, self.cache)
        return self._full


def defer(raw: Field, cache: RemedyCache | None = None) -> Deferred:
    """The pending remedy of ``raw`` (solved with ``flatness="none"``); applied at once when its
    reach meets the terminal cells.  ``cache`` the remedy's factors (:func:`remedied`)."""
    D = unresolved(raw)
    if not D.any():
        return Deferred(raw, None)
    touched = grown(D, MARGIN)
    d = Deferred(raw, touched, cache)
    if (touched & (raw.start_cells | raw.goal_cells)).any():
        d.apply()
    return d
