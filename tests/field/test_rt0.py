"""The face-flux (RT0) guidance: wall fluxes, divergence, convergence, terminals.

:mod:`hpfviz.field.sampling` interpolates the guidance from the finite-volume face fluxes.
What must hold: the normal component on every Neumann wall face is exactly 0 (Dirichlet walls
push away), each ordinary cell is divergence free up to the solver's tolerance, the face values
converge to the analytic gradient at second order, and the terminals launch and catch."""

import numpy as np
import pytest

from hpfviz.field import Grid, solve
from hpfviz.field.sampling import face_flux, sample_faces, sample_rt


def layout(seed=4, n=40, p=0.25):
    rng = np.random.default_rng(seed)
    b = rng.random((n, n)) < p
    b[0, 0] = b[-1, -1] = False
    b[1, 0] = b[0, 1] = b[-2, -1] = b[-1, -2] = False
    return b, Grid(nx=n, ny=n, resolution=0.5), (0.25, 0.25), ((n - 0.5) * 0.5, (n - 0.5) * 0.5)


def wall_flags(free):
    p = np.pad(free, 1, constant_values=False)
    return ~p[1:-1, :-2], ~p[1:-1, 2:], ~p[:-2, 1:-1], ~p[2:, 1:-1]  # west, east, south, north


def ordinary(f):
    return f.free & ~f.start_cells & ~f.goal_cells


@pytest.mark.parametrize("seed", [1, 4, 8])
def test_neumann_wall_fluxes_are_exactly_zero(seed):
    f = solve(*layout(seed))
    F = f.faces
    for ch, wall in enumerate(wall_flags(f.free)):
        assert np.all(F[..., ch][ordinary(f) & wall] == 0.0)
        # the terminals' own values never point into a wall either
        outward = -1.0 if ch in (0, 2) else 1.0
        assert np.all(F[..., ch][f.free & wall] * outward <= 0.0)


def test_dirichlet_walls_push_away():
    f = solve(*layout(4), bc="dirichlet")
    for ch, wall in enumerate(wall_flags(f.free)):
        outward = -1.0 if ch in (0, 2) else 1.0
        assert np.all(f.faces[..., ch][ordinary(f) & wall] * outward < 0.0)


@pytest.mark.parametrize("bc", ["neumann", "dirichlet"])
def test_ordinary_cells_are_divergence_free(bc):
    """Up to the solver tolerance, except in exactly flat regions (one-cell-wide dead ends:
    there the harmonic flux is exactly 0 and the escape flow of the flatness remedy leads out)."""
    f = solve(*layout(5), bc=bc, tol=1e-12)
    F = f.faces
    div = (F[..., 1] - F[..., 0]) + (F[..., 3] - F[..., 2])  # h x divergence [1/m]
    scale = np.abs(F[..., :4][f.free]).max()
    raw = solve(*layout(5), bc=bc, tol=1e-12, flatness="none").faces
    flat = np.abs(raw[..., :4]).max(axis=2) <= 1e-12 * scale
    near = flat.copy()  # and the cells at their mouths, which the escape flow enters
    near[1:] |= flat[:-1]
    near[:-1] |= flat[1:]
    near[:, 1:] |= flat[:, :-1]
    near[:, :-1] |= flat[:, 1:]
    assert np.abs(div[ordinary(f) & ~near]).max() <= 1e-8 * scale
    assert np.abs(div[ordinary(f) & near & ~flat]).max() <= 2e-3 * scale
    assert div[f.goal_cells & f.free].sum() < 0  # the sink, where the flow ends


def test_shared_faces_agree_between_neighbours():
    """Normal continuity: both cells of an interior face carry the same value."""
    f = solve(*layout(2))
    o = ordinary(f)
    both = o[:, 1:] & o[:, :-1]
    assert np.array_equal(f.faces[:, :-1, 1][both], f.faces[:, 1:, 0][both])
    both = o[1:, :] & o[:-1, :]
    assert np.array_equal(f.faces[:-1, :, 3][both], f.faces[1:, :, 2][both])


def face_error(n, harmonic_square):
    """Max error of the face values against -dV/dn at the face midpoints (interior faces)."""
    solve_n, _, exact_descent = harmonic_square
    prob, V, _, X, Y = solve_n(n)
    h = 1.0 / n
    xs, ys = X[0], Y[:, 0]
    Fx, Fy = face_flux(V, prob.domain, prob.cx, prob.cy, h)
    ex, _ = exact_descent((np.arange(1, n) * h)[None, :], ys[:, None])
    _, ey = exact_descent(xs[None, :], (np.arange(1, n) * h)[:, None])
    return max(np.abs(Fx[:, 1:-1] - ex).max(), np.abs(Fy[1:-1, :] - ey).max())


def test_face_values_converge_at_second_order(harmonic_square):
    errs = [face_error(n, harmonic_square) for n in (16, 32, 64)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 1.8), (errs, orders)


def test_numpy_and_compiled_samplers_agree():
    f = solve(*layout(4))
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.5, f.grid.width + 0.5, (500, 2))
    a = sample_faces(f.faces, f.grid.resolution, pts)
    b = np.array([sample_rt(f.faces, 1.0 / f.grid.resolution, x, y) for x, y in pts])
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(f.guidance(pts), a)


@pytest.mark.parametrize("offset", [(0.2, -0.2), (-0.45, 0.45), (0.0, 0.0), (0.3, 0.35)])
def test_goal_point_is_the_rest_point(offset):
    """Inside the goal cell the guidance points at its rest point and vanishes there: the goal
    point itself, or (a goal within a quarter cell of a face) the nearest point a quarter cell
    inside; the flow from anywhere ends there."""
    n, h = 24, 0.25
    b = np.zeros((n, n), dtype=bool)
    b[n // 2, 3 : n - 6] = True
    gi = n - 4
    goal = ((gi + 0.5 + offset[0]) * h, (gi + 0.5 + offset[1]) * h)
    f = solve(b, Grid(nx=n, ny=n, resolution=h), (2.5 * h, 2.5 * h), goal)
    frac = 0.5 + np.asarray(offset)
    expect = np.asarray(goal) + (np.clip(frac, 0.25, 0.75) - frac) * h
    np.testing.assert_allclose(f.equilibrium, expect, atol=1e-12)
    eq = np.asarray(f.equilibrium)
    assert np.allclose(f.guidance(eq[None, :]), 0.0, atol=1e-15)
    ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = eq + 0.1 * h * np.column_stack([np.cos(ang), np.sin(ang)])
    g = f.guidance(ring)
    assert np.all(np.sum(g * (eq - ring), axis=1) > 0)
    tr = f.trace_exact((1.0, 4.5))
    assert tr.reached and np.allclose(tr.points[-1], goal)


def test_start_launches_toward_the_goal():
    """A start at a cell centre is a stagnation point of the plain RT0 field of its cell; the
    source cells carry the outflow direction instead."""
    n, h = 20, 0.5
    b = np.zeros((n, n), dtype=bool)
    f = solve(b, Grid(nx=n, ny=n, resolution=h), (2.25, 2.25), (8.25, 7.75))
    g = f.guidance(np.array([f.start]))[0]
    to_goal = np.asarray(f.goal) - np.asarray(f.start)
    assert g @ to_goal > 0.9 * np.linalg.norm(g) * np.linalg.norm(to_goal)


def test_exact_trace_records_cells_faces_and_times():
    f = solve(*layout(6))
    tr = f.trace_exact()
    assert tr.reached
    assert np.all(f.free[tr.cells[:, 0], tr.cells[:, 1]])
    steps = np.abs(np.diff(tr.cells, axis=0)).sum(axis=1)
    assert np.all(steps == 1)  # face neighbours, one face at a time
    # the exit face names the next cell
    d = {0: (0, -1), 1: (0, 1), 2: (-1, 0), 3: (1, 0)}
    for k in range(len(tr.cells) - 1):
        assert tuple(tr.cells[k + 1] - tr.cells[k]) == d[int(tr.exit_faces[k])]
    assert tr.exit_faces[-1] == -1 and np.all(tr.times[:-1] >= 0)
    assert np.allclose(tr.points[0], f.start) and np.allclose(tr.points[-1], f.goal)


def test_one_cell_dead_end_leads_out():
    """A one-cell-wide dead end has exactly zero harmonic flux; its escape flow leads out the
    shortest way, and the trace from its far end reaches the goal."""
    n, h = 12, 0.5
    b = np.zeros((n, n), dtype=bool)
    b[2, 0:8] = b[4, 0:8] = True  # the corridor y = 3 between two walls, open at x = 8
    b[3, 0] = True
    f = solve(b, Grid(nx=n, ny=n, resolution=h), (5.25, 5.25), (5.75, 0.75))
    raw = solve(b, Grid(nx=n, ny=n, resolution=h), (5.25, 5.25), (5.75, 0.75), flatness="none")
    assert np.all(np.abs(raw.faces[3, 1:6, :4]) < 1e-14)  # exactly flat (round-off at most)
    assert np.all(f.faces[3, 1:7, 1] > 0)  # east, toward the opening
    tr = f.trace_exact((0.75, 1.75))
    assert tr.reached and not f.blocked[tr.cells[:, 0], tr.cells[:, 1]].any()
