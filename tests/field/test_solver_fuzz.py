"""Property: on random layouts (any size from 1 cell wide to past the multigrid's first
coarsening, thin walls, either boundary setting, terminal disks of several radii) the default
multigrid and the direct solver give the same field.  (A fuzz run of this kind, 3,300 cases,
found the direct solver failing when a goal disk reached a walled-in cell.)"""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hpfviz.errors import UserError
from hpfviz.field import Grid, solve


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), ny=st.sampled_from([1, 2, 3, 17, 65, 90]),
       nx=st.sampled_from([1, 2, 5, 33, 80, 101]), bc=st.sampled_from(["neumann", "dirichlet"]),
       radius=st.sampled_from([0.05, 0.2, 0.5]))
def test_gmg_equals_direct_on_random_layouts(seed, ny, nx, bc, radius):
    rng = np.random.default_rng(seed)
    h = 0.1
    b = rng.random((ny, nx)) < rng.uniform(0.0, 0.4)
    for _ in range(rng.integers(0, 6)):  # thin walls
        j, i = rng.integers(0, ny), rng.integers(0, nx)
        b[j : j + rng.integers(1, 40), i : i + rng.integers(1, 3)] = True
    s = ((rng.integers(0, nx) + 0.5) * h, (rng.integers(0, ny) + 0.5) * h)
    g = ((rng.integers(0, nx) + 0.5) * h, (rng.integers(0, ny) + 0.5) * h)
    b[int(s[1] / h), int(s[0] / h)] = b[int(g[1] / h), int(g[0] / h)] = False
    grid = Grid(nx=nx, ny=ny, resolution=h)
    try:
        ref = solve(b, grid, s, g, bc=bc, method="direct", terminal_radius=radius, flatness="none")
    except UserError:
        return  # start and goal share cells, or the start is cut off: not a layout to solve
    f = solve(b, grid, s, g, bc=bc, method="gmg", terminal_radius=radius, flatness="none")
    assert f.info.residual <= 1e-10 and f.info.iterations <= 40
    assert np.array_equal(np.isnan(f.potential), np.isnan(ref.potential))
    assert np.nanmax(np.abs(f.potential - ref.potential), initial=0.0) <= 1e-7
