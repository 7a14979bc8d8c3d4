"""The world's outer border is a wall (eq. 1): no flow across it, also for clamped samplers.

The compiled sim samples ``descent`` with plain bilinear interpolation clamped to the outermost
cell centres, so the border cells must carry no outward normal component
(:func:`hpfviz.field.guidance.clip_border`)."""

import numpy as np

from hpfviz.field import Grid, solve
from hpfviz.field.guidance import bilinear


def field():
    n, h = 30, 0.1
    b = np.zeros((n, n), dtype=bool)
    b[10:20, 12:16] = True  # a box: the streamlines bend toward the border
    return solve(b, Grid(nx=n, ny=n, resolution=h), (0.45, 1.55), (2.55, 1.45))


def test_border_cells_have_no_outward_component():
    f = field()
    d, m = f.descent, f.free
    assert np.all(d[:, 0, 0][m[:, 0]] >= 0) and np.all(d[:, -1, 0][m[:, -1]] <= 0)
    assert np.all(d[0, :, 1][m[0, :]] >= 0) and np.all(d[-1, :, 1][m[-1, :]] <= 0)


def test_clamped_flow_stays_inside():
    """Unit-speed Euler flow on the plain bilinear descent from every border cell centre."""
    f = field()
    h, n = f.grid.resolution, f.grid.nx
    ring = f.free.copy()
    ring[1:-1, 1:-1] = False
    iy, ix = np.nonzero(ring)
    x = np.column_stack([(ix + 0.5) * h, (iy + 0.5) * h])
    lo = np.full(len(x), np.inf)
    for _ in range(400):
        g = bilinear(f.descent, h, x)
        nrm = np.linalg.norm(g, axis=1, keepdims=True)
        x = x + 0.02 * h * np.where(nrm > 0, g / np.where(nrm > 0, nrm, 1), 0)
        lo = np.minimum(lo, np.minimum(x.min(axis=1), n * h - x.max(axis=1)))
    assert lo.min() >= 0.5 * h - 1e-9  # never beyond the border cells' centres
