"""A whole multigrid solve with every packed kind of level (packed fine level, two packed coarse
levels and the transfers between them, the exact last level) against a direct solve, and the
compiled passes outside the solve against their array-expression definitions."""

import numpy as np
import pytest

from hpfviz.field import Grid, build_problem, solve
from hpfviz.field import gmg as G
from hpfviz.field.engine import flux_stats, raw_stats
from hpfviz.field.sampling import face_differences, face_flux


def cluttered(ny=261, nx=303, seed=1, grain=8):
    """Odd-sided room with random boxes and a long wall on a ``grain``-cell lattice (so 2x2 blocks
    do not leak across them down to level 3): > 65k cells, so level 2 of the hierarchy still
    has more than COARSEST unknowns (two packed coarse levels)."""
    rng = np.random.default_rng(seed)
    b = np.zeros((ny, nx), dtype=bool)
    for _ in range(40):
        j, i = grain * rng.integers(1, ny // grain - 2), grain * rng.integers(1, nx // grain - 2)
        b[j : j + grain * rng.integers(1, 3), i : i + grain * rng.integers(1, 3)] = True
    w = grain * (nx // grain // 2)
    b[: int(0.7 * ny), w : w + grain] = True
    b[:6, :6] = b[-6:, -6:] = False
    grid = Grid(nx=nx, ny=ny, resolution=0.05)
    return b, grid, (0.12, 0.12), ((nx - 2.5) * 0.05, (ny - 2.5) * 0.05)


@pytest.mark.parametrize("bc", ["neumann", "dirichlet"])
def test_gmg_solve_equals_a_direct_solve(bc):
    b, grid, start, goal = cluttered()
    prob, _, _ = build_problem(b, grid, start, goal, bc=bc, start_stencil=True)
    gm = G.GMG(G.Level(*prob.stencil()[:4]))
    assert gm.fine is not None and len(gm.packed_levels) >= 2  # fine, 2+ packed coarse, last level
    ref = solve(b, grid, start, goal, bc=bc, method="direct", flatness="none")
    f = solve(b, grid, start, goal, bc=bc, method="gmg", flatness="none")
    assert f.info.method == "gmg" and f.info.residual <= 1e-10 and f.info.iterations <= 25
    assert np.array_equal(np.isnan(f.potential), np.isnan(ref.potential))
    assert np.nanmax(np.abs(f.potential - ref.potential)) <= 1e-8
    scale = np.abs(ref.faces[..., :4]).max()
    assert np.abs(f.faces - ref.faces).max() <= 1e-6 * scale
    assert np.abs(f.descent - ref.descent).max() <= 1e-6 * scale
    assert f.stats.free_cells == ref.stats.free_cells and f.stats.unreachable_cells == ref.stats.unreachable_cells
    # the gradient stats agree to the solve's error (a Dirichlet field is very flat in places)
    assert f.stats.median_grad == pytest.approx(ref.stats.median_grad, rel=1e-6, abs=1e-6 * scale)
    assert f.stats.min_descent == pytest.approx(ref.stats.min_descent, rel=1e-4, abs=1e-6 * scale)


@pytest.mark.parametrize("bc", ["neumann", "dirichlet"])
def test_compiled_face_differences_and_stats_equal_their_definitions(bc):
    b, grid, start, goal = cluttered(ny=57, nx=43, seed=2)
    f = solve(b, grid, start, goal, bc=bc, method="direct", flatness="none")
    prob, h = f.problem, grid.resolution
    assert prob is not None
    rng = np.random.default_rng(3)
    cx, cy = prob.cx * rng.uniform(0.5, 2.0, prob.cx.shape), prob.cy * rng.uniform(0.5, 2.0, prob.cy.shape)
    dx, dy = face_differences(f.potential, prob.domain, cx, cy, prob.wall_c, prob.wall_value)
    W = np.where(prob.domain, f.potential, 0.0)
    ref_dx = np.zeros_like(dx)
    ref_dy = np.zeros_like(dy)
    ref_dx[:, 1:-1] = cx[:, 1:-1] * (W[:, 1:] - W[:, :-1])
    ref_dy[1:-1, :] = cy[1:-1, :] * (W[1:, :] - W[:-1, :])
    interior_x = np.zeros(dx.shape, dtype=bool)
    interior_x[:, 1:-1] = prob.domain[:, 1:] & prob.domain[:, :-1]
    interior_y = np.zeros(dy.shape, dtype=bool)
    interior_y[1:-1, :] = prob.domain[1:, :] & prob.domain[:-1, :]
    assert np.array_equal(dx[interior_x], ref_dx[interior_x]) and np.array_equal(dy[interior_y], ref_dy[interior_y])
    if not prob.wall_c:  # Neumann: every other face is insulating
        assert np.array_equal(dx, ref_dx) and np.array_equal(dy, ref_dy)
    Fx, Fy = face_flux(f.potential, prob.domain, prob.cx, prob.cy, h, prob.wall_c, prob.wall_value)
    g = np.zeros(f.potential.shape + (2,))
    g[..., 0] = 0.5 * (Fx[:, 1:] + Fx[:, :-1])
    g[..., 1] = 0.5 * (Fy[1:, :] + Fy[:-1, :])
    g[~prob.domain] = 0.0
    for floor in (0.0, 1e-3):
        got = flux_stats(Fx, Fy, prob.domain, f.goal_cells, h, floor=floor)
        assert got == raw_stats(f.potential, g, prob.domain, f.goal_cells, b, h, floor=floor)
    m = prob.domain & ~f.goal_cells
    mag = np.hypot(g[m][:, 0], g[m][:, 1])
    mn, med, flat = flux_stats(Fx, Fy, prob.domain, f.goal_cells, h, floor=1e-3)
    assert mn == pytest.approx(mag.min(), rel=1e-15) and med == pytest.approx(np.median(mag), rel=1e-15)
    assert flat == int((mag * h <= 1e-3).sum()) and 0 < flat < m.sum()
    inner = prob.domain & ~f.goal_cells
    dmag = np.hypot(f.descent[inner][:, 0], f.descent[inner][:, 1])
    assert f.stats.min_descent == pytest.approx(dmag.min(), rel=1e-15)
    assert f.stats.flat_cells_after == int((dmag == 0).sum())
