"""A solved field's rest point, read from the cells holding the goal point only, is the one the
scan of every cell finds (:func:`~hpfviz.field.sampling.rest_point`), bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hpfviz.errors import UserError
from hpfviz.field.engine import solve
from hpfviz.field.grid import Grid
from hpfviz.field.sampling import rest_point, rest_point_at_goal


@pytest.mark.parametrize("seed", range(40))
def test_the_rest_point_of_a_solve_is_the_full_scans(seed):
    rng = np.random.default_rng(seed)
    ny, nx = (int(k) for k in rng.integers(3, 30, 2))
    h = float(rng.choice([0.1, 0.25, 1.0]))
    grid = Grid(nx=nx, ny=ny, resolution=h)
    blocked = rng.random((ny, nx)) < 0.15
    # goals at cell centres, on faces, on corners, on the world's border, anywhere
    kind = seed % 4
    gi, gj = int(rng.integers(0, nx)), int(rng.integers(0, ny))
    goal = {0: ((gi + 0.5) * h, (gj + 0.5) * h), 1: (gi * h, (gj + 0.5) * h), 2: (gi * h, gj * h),
            3: (float(rng.uniform(0, nx * h)), float(rng.uniform(0, ny * h)))}[kind]
    start = (float(rng.uniform(0, nx * h)), float(rng.uniform(0, ny * h)))
    for j, i in ((int(goal[1] / h - 1e-9), int(goal[0] / h - 1e-9)), (int(start[1] / h), int(start[0] / h))):
        blocked[max(min(j, ny - 1), 0), max(min(i, nx - 1), 0)] = False
    try:
        f = solve(blocked, grid, start, goal, terminal_radius=float(rng.uniform(0.0, 2.0)) * h,
                  flatness="none" if seed % 2 else "relative")
    except UserError:
        pytest.skip("a random layout without a solvable start and goal")
    want = rest_point(f.faces, h, f.goal)
    assert rest_point_at_goal(f.faces, h, f.goal) == want
    assert f.equilibrium == want
    # other faces than the solve's (its hint left behind): the full scan
    other = f.faces.copy()
    other[..., 4:] = -1.0
    k = (int(rng.integers(0, ny)), int(rng.integers(0, nx)))
    other[k[0], k[1], 4:] = (0.5, 0.25)
    g = dataclasses.replace(f, faces=other, _cache={"goal_kink_faces": f.faces})
    assert g.equilibrium == rest_point(other, h, f.goal) == ((k[1] + 0.5) * h, (k[0] + 0.25) * h)
