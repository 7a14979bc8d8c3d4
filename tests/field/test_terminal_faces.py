"""The terminal cells' part of the faces, bit for bit: a solved field's rest point read from the
cells holding the goal point only equals the scan of every cell
(:func:`~hpfviz.field.sampling.rest_point`), and a source set that fills its bounding box gets
the launch vector its labelled component gets."""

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


@pytest.mark.parametrize("seed", range(30))
def test_a_full_box_of_source_cells_launches_as_its_labelled_component(seed):
    """build_faces takes a source set that fills its bounding box as one component without
    labelling it; the same cells among other components (labelled) get the same values."""
    from scipy import ndimage

    from hpfviz.field.problem import reachable
    from hpfviz.field.sampling import build_faces, face_flux

    rng = np.random.default_rng(seed)
    ny, nx = (int(k) for k in rng.integers(8, 24, 2))
    h = 0.1
    domain = reachable(~(rng.random((ny, nx)) < 0.2), np.ones((ny, nx), dtype=bool))
    bh, bw = (int(k) for k in rng.integers(1, 4, 2))
    j0, i0 = int(rng.integers(0, ny - bh)), int(rng.integers(0, nx - bw))
    domain[j0:j0 + bh, i0:i0 + bw] = True
    src = np.zeros((ny, nx), dtype=bool)
    src[j0:j0 + bh, i0:i0 + bw] = True
    near = ndimage.binary_dilation(src, iterations=2)
    far = np.argwhere(domain & ~near)
    gj, gi = far[int(rng.integers(0, len(far)))]
    goal_cells = np.zeros((ny, nx), dtype=bool)
    goal_cells[gj, gi] = True
    goal = ((gi + 0.5) * h, (gj + 0.5) * h)
    ej, ei = far[int(rng.integers(0, len(far)))]
    if goal_cells[ej, ei]:
        pytest.skip("the extra source cell fell on the goal")
    extra = src.copy()
    extra[ej, ei] = True
    V = np.where(domain, rng.random((ny, nx)), np.nan)
    fx, fy = np.ones((ny, nx + 1)), np.ones((ny + 1, nx))
    Fx, Fy = face_flux(V, domain, fx, fy, h)
    a = build_faces(Fx, Fy, domain, src, goal_cells, goal, h)
    b = build_faces(Fx, Fy, domain, extra, goal_cells, goal, h)
    around = np.zeros((ny, nx), dtype=bool)
    around[max(ej - 1, 0):ej + 2, max(ei - 1, 0):ei + 2] = True
    keep = ~around
    np.testing.assert_array_equal(a[keep].view(np.uint64), b[keep].view(np.uint64))
