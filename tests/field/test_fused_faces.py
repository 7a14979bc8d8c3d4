"""The face values of a Neumann field computed straight from the potential
(:func:`hpfviz.field.fused.potential_faces`) are the ones :func:`build_faces` builds from
:func:`face_flux`, bit for bit (signed zeros included), and a re-plan with the remedy deferred
gives the field a ``flatness="none"`` solve through the face fluxes gives."""

from __future__ import annotations

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hpfviz.field import engine
from hpfviz.field.engine import solve
from hpfviz.field.fused import potential_faces
from hpfviz.field.grid import Grid
from hpfviz.field.problem import build_problem, reachable
from hpfviz.field.sampling import build_faces, face_flux


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def random_layout(rng: np.random.Generator, ny: int, nx: int) -> np.ndarray:
    m = rng.random((ny, nx)) < rng.uniform(0.0, 0.5)
    for _ in range(int(rng.integers(0, 3))):
        j, i = int(rng.integers(0, ny)), int(rng.integers(0, nx))
        if rng.random() < 0.5:
            m[j, i:] = True
        else:
            m[j:, i] = True
    return m


@given(st.integers(0, 2**32 - 1), st.integers(1, 30), st.integers(1, 30))
@settings(max_examples=300, deadline=None)
@example(0, 1, 1)
@example(1, 1, 23)
@example(2, 23, 1)
def test_potential_faces_equal_the_faces_of_the_fluxes(seed, ny, nx):
    rng = np.random.default_rng(seed)
    domain = reachable(~random_layout(rng, ny, nx), rng.random((ny, nx)) < 0.2)
    # an arbitrary potential: NaN off the domain, ties and exact zeros on it (flat pockets)
    V = np.where(rng.random((ny, nx)) < 0.3, np.round(rng.random((ny, nx)), 1), rng.random((ny, nx)))
    V = np.where(domain, V, np.nan)
    cx, cy = rng.random((ny, nx + 1)), rng.random((ny + 1, nx))
    cx[rng.random(cx.shape) < 0.3] = 0.0
    src = domain & (rng.random((ny, nx)) < 0.1)
    goal_cells = domain & ~src & (rng.random((ny, nx)) < 0.05)
    goal = (float(rng.uniform(0, nx)) * 0.1, float(rng.uniform(0, ny)) * 0.1)
    h = 0.1
    Fx, Fy = face_flux(V, domain, cx, cy, h)
    want = build_faces(Fx, Fy, domain, src, goal_cells, goal, h)
    got = potential_faces(V, domain, cx, cy, h, src, goal_cells, goal)
    np.testing.assert_array_equal(bits(got), bits(want))


def test_a_deferred_solve_gives_the_faces_of_the_flux_path(monkeypatch):
    n = 96
    grid = Grid(nx=n, ny=n, resolution=0.1)
    blocked = np.zeros((n, n), dtype=bool)
    blocked[: 60, 40:43] = True
    blocked[70:, 20] = True  # a dead end: flat, unremedied
    start, goal = (1.05, 1.05), (8.95, 8.95)
    fused = solve(blocked, grid, start, goal, flatness="none", terminal_radius=0.3)
    prob, s_cells, g_cells = build_problem(blocked, grid, start, goal, terminal_radius=0.3, start_stencil=True)
    Fx, Fy = face_flux(fused.potential, prob.domain, prob.cx, prob.cy, grid.resolution)
    want = build_faces(Fx, Fy, prob.domain, s_cells & prob.fixed, g_cells, goal, grid.resolution)
    np.testing.assert_array_equal(bits(fused.faces), bits(want))
    # the solve takes the fused path only for Neumann faces without a remedy
    calls = []
    monkeypatch.setattr(engine, "potential_faces", lambda *a: calls.append(1) or potential_faces(*a))
    solve(blocked, grid, start, goal, flatness="relative", terminal_radius=0.3)
    solve(blocked, grid, start, goal, flatness="none", bc="dirichlet", terminal_radius=0.3)
    assert not calls
    solve(blocked, grid, start, goal, flatness="none", terminal_radius=0.3)
    assert calls == [1]
