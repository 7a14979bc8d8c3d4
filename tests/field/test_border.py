"""The world's outer border is a wall (eq. 1): no flow across it.

The face-flux guidance (:mod:`hpfviz.field.sampling`) carries the solved flux of every face;
the outer faces are insulating, so their values are exactly 0 and points beyond the border
(clamped to it) see no outward component either."""

import numpy as np

from hpfviz.field import Grid, solve


def field():
    n, h = 30, 0.1
    b = np.zeros((n, n), dtype=bool)
    b[10:20, 12:16] = True  # a box: the streamlines bend toward the border
    return solve(b, Grid(nx=n, ny=n, resolution=h), (0.45, 1.55), (2.55, 1.45))


def test_border_faces_carry_no_flux():
    f = field()
    F, m = f.faces, f.free
    assert np.all(F[:, 0, 0][m[:, 0]] == 0) and np.all(F[:, -1, 1][m[:, -1]] == 0)
    assert np.all(F[0, :, 2][m[0, :]] == 0) and np.all(F[-1, :, 3][m[-1, :]] == 0)


def test_flow_stays_inside():
    """Unit-speed Euler flow of ``guidance()`` from every border cell centre never leaves the world."""
    f = field()
    h, n = f.grid.resolution, f.grid.nx
    ring = f.free.copy()
    ring[1:-1, 1:-1] = False
    iy, ix = np.nonzero(ring)
    x = np.column_stack([(ix + 0.5) * h, (iy + 0.5) * h])
    lo = np.full(len(x), np.inf)
    for _ in range(400):
        x = x + 0.02 * h * f.guidance(x, unit=True)
        lo = np.minimum(lo, np.minimum(x.min(axis=1), n * h - x.max(axis=1)))
    assert lo.min() > 0.0
