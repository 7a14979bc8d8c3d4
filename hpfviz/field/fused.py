"""The face values of a Neumann field straight from its potential (:func:`potential_faces`): the
re-plan's guidance without the face-flux arrays in between.

:func:`~hpfviz.field.sampling.build_faces` reads the face fluxes of
:func:`~hpfviz.field.sampling.face_flux`, two arrays as large as a third of the faces, written and
read back once each.  A re-plan whose flatness remedy waits (:mod:`hpfviz.field.deferred`) needs
no fluxes but these, so it computes each cell's four fluxes where it writes the cell's values,
with the very operations of the face-flux kernel (strict arithmetic: the same numbers).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._jit import jit, jit_inline
from ._types import BoolArray, FloatArray, PointLike
from .sampling import NO_KINK, _push_cell, _terminal_faces


@jit_inline
def _flux_x(V: FloatArray, domain: BoolArray, cx: FloatArray, mh: float, j: int, i: int) -> float:
    """``Fx[j, i]`` of :func:`_interior_fluxes` (the same operations: the same value)."""
    if i == 0 or i == V.shape[1]:
        return 0.0 / mh
    a = V[j, i] if domain[j, i] else 0.0
    b = V[j, i - 1] if domain[j, i - 1] else 0.0
    f: float = cx[j, i] * (a - b) / mh
    return f


@jit_inline
def _flux_y(V: FloatArray, domain: BoolArray, cy: FloatArray, mh: float, j: int, i: int) -> float:
    """``Fy[j, i]`` of :func:`_interior_fluxes`."""
    if j == 0 or j == V.shape[0]:
        return 0.0 / mh
    a = V[j, i] if domain[j, i] else 0.0
    b = V[j - 1, i] if domain[j - 1, i] else 0.0
    f: float = cy[j, i] * (a - b) / mh
    return f


@jit
def _fill_push_potential(V: FloatArray, domain: BoolArray, cx: FloatArray, cy: FloatArray, mh: float,
                         rt: FloatArray) -> None:
    """:func:`_fill_push` of the Neumann face fluxes of ``V`` (``mh`` = -h), computed per cell:
    row j's domain cells, then row j-1's cells off the domain, whose push-out reads the values of
    their neighbours in rows j-2..j, all written by then (the same numbers as the fluxes)."""
    ny, nx = domain.shape
    for j in range(ny + 1):
        if j < ny:
            for i in range(nx):
                if domain[j, i]:
                    rt[j, i, 0] = _flux_x(V, domain, cx, mh, j, i)
                    rt[j, i, 1] = _flux_x(V, domain, cx, mh, j, i + 1)
                    rt[j, i, 2] = _flux_y(V, domain, cy, mh, j, i)
                    rt[j, i, 3] = _flux_y(V, domain, cy, mh, j + 1, i)
                rt[j, i, 4] = rt[j, i, 5] = NO_KINK
        if j >= 1:
            for i in range(nx):
                if not domain[j - 1, i]:
                    _push_cell(domain, rt, rt[:, :, 0], rt[:, :, 0], False, j - 1, i)  # no fluxes read



def potential_faces(
    V: FloatArray, domain: npt.ArrayLike, cx: FloatArray, cy: FloatArray, h: float, source_cells: BoolArray,
    goal_cells: BoolArray, goal: PointLike,
) -> FloatArray:
    """``build_faces(*face_flux(V, domain, cx, cy, h), domain, source_cells, goal_cells, goal, h)``
    of a Neumann problem (``wall_c = 0``), bit for bit, in one compiled pass over the potential
    that writes each cell's face values once (no face-flux arrays)."""
    domain = np.ascontiguousarray(domain, dtype=np.bool_)
    ny, nx = domain.shape
    rt = np.empty((ny, nx, 6))
    _fill_push_potential(np.ascontiguousarray(V, dtype=float), domain, np.ascontiguousarray(cx, dtype=float),
                         np.ascontiguousarray(cy, dtype=float), -h, rt)
    return _terminal_faces(rt, domain, source_cells, goal_cells, goal, h)
