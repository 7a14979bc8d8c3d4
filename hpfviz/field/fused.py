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

from ._jit import jit
from ._types import BoolArray, FloatArray, PointLike
from .sampling import NO_KINK, _push_cell, _terminal_faces


@jit
def _fill_push_potential(V: FloatArray, domain: BoolArray, cx: FloatArray, cy: FloatArray, mh: float,
                         rt: FloatArray) -> None:
    """:func:`~hpfviz.field.sampling._fill_push` of the Neumann face fluxes of ``V`` (``mh`` = -h):
    each domain cell's four fluxes by the operations of
    :func:`~hpfviz.field.sampling._interior_fluxes` (a neighbour off the domain counts as 0, the
    world's outer faces are ``0 / mh``); row j's domain cells, then row j-1's cells off the domain,
    whose push-out reads their neighbours' values in rows j-2..j, all written by then."""
    ny, nx = domain.shape
    for j in range(ny + 1):
        if j < ny:
            for i in range(nx):
                rt[j, i, 4] = NO_KINK
                rt[j, i, 5] = NO_KINK
                if not domain[j, i]:
                    continue
                v = V[j, i]
                if i == 0:
                    w = 0.0 / mh
                else:
                    b = V[j, i - 1] if domain[j, i - 1] else 0.0
                    w = cx[j, i] * (v - b) / mh
                if i == nx - 1:
                    e = 0.0 / mh
                else:
                    b = V[j, i + 1] if domain[j, i + 1] else 0.0
                    e = cx[j, i + 1] * (b - v) / mh
                if j == 0:
                    s = 0.0 / mh
                else:
                    b = V[j - 1, i] if domain[j - 1, i] else 0.0
                    s = cy[j, i] * (v - b) / mh
                if j == ny - 1:
                    n = 0.0 / mh
                else:
                    b = V[j + 1, i] if domain[j + 1, i] else 0.0
                    n = cy[j + 1, i] * (b - v) / mh
                rt[j, i, 0] = w
                rt[j, i, 1] = e
                rt[j, i, 2] = s
                rt[j, i, 3] = n
        if j >= 1:
            r0 = rt[:, :, 0]  # no fluxes read
            for i in range(nx):
                if not domain[j - 1, i]:
                    _push_cell(domain, rt, r0, r0, False, j - 1, i)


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
