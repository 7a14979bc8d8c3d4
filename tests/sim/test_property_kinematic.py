"""Property: kinematic HPF runs never collide, on random layouts (small grids, explicit seeds).

The gradient flow of a harmonic potential cannot enter an obstacle: the Neumann (insulating)
walls make the normal component of the guidance vanish there (docs/field.md).  Layouts are random
rectangles and disks in a 3 m x 3 m world on a 30 x 30 grid (h = 0.1 m); start and goal are
random free points; layouts the scenario rejects (start/goal blocked or disconnected) are
skipped.

What holds: the field sees rasterised obstacles, so they are inflated by more than the cell
half-diagonal h/sqrt(2) (the scenario's ``field.inflate``: every cell an exact shape touches is
then blocked).  Neumann paths run *along* walls (docs/field.md); the face-flux guidance has zero
normal flux on every wall face, so the flow never crosses into a blocked cell, and a blocked cell
is at least 0.04 h from the exact shape.  The property asserted: every trajectory point strictly
outside every obstacle's exact geometry.  Starts on the border ring are tested apart
(``test_border_cells``).  The last test shows the check failing for an under-damped law.
"""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from hpfviz.field import solve_field
from hpfviz.scenario import Scenario
from hpfviz.sim import free_cell_starts, simulate_batch

W = 3.0
H = 0.1
GRAZE_M = 0.02 * H


def layout(seed: int, n_obstacles: int):
    rng = np.random.default_rng(seed)
    obstacles = []
    for _ in range(n_obstacles):
        if rng.random() < 0.6:
            w, h = rng.uniform(0.2, 1.0, 2)
            x, y = rng.uniform(0, W - w), rng.uniform(0, W - h)
            obstacles.append({"kind": "rect", "x": x, "y": y, "w": w, "h": h})
        else:
            obstacles.append({"kind": "circle", "x": rng.uniform(0.3, W - 0.3), "y": rng.uniform(0.3, W - 0.3),
                              "r": rng.uniform(0.1, 0.4)})
    start, goal = rng.uniform(0.15, W - 0.15, 2), rng.uniform(0.15, W - 0.15, 2)
    sc = Scenario.model_validate({"world": {"width": W, "height": W, "resolution": H}, "obstacles": obstacles,
                                  "start": start.tolist(), "goal": goal.tolist(),
                                  "field": {"inflate": 0.75 * H}})
    return sc, rng


@settings(max_examples=20, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(0, 6))
def test_kinematic_never_collides(seed, n):
    sc, rng = layout(seed, n)
    try:
        sc.check_layout()
    except ValidationError:
        return  # start or goal blocked, or no free path: not a layout to navigate
    field = solve_field(sc)
    # the scenario start plus a few random free cells as further starts
    free = np.argwhere(field.free)
    pick = free[rng.choice(len(free), size=min(8, len(free)), replace=False)]
    starts = np.vstack([sc.start, (pick[:, ::-1] + 0.5) * H])
    b = simulate_batch(sc, starts, [("kinematic", {"scaling": "unit", "a": 0.5}), ("kinematic", {"K": 1.0})],
                       field=field, duration=20.0, dt=0.01, record_every=1)
    shapes = sc.shapes()
    if shapes:  # obstacles: the exact geometry; the outer border is test_border_cells' matter
        p = b.trajectories.reshape(-1, 2)
        depth = np.min([s.signed_distance(p) for s in shapes])
        assert depth > 0.0, (seed, n, depth)


def test_border_cells():
    """Every free cell of the border ring as a start: no run ends inside a wall or an obstacle
    (the worst were corner cuts of up to 4.9 mm, before the sim's ghost vectors pointed out
    of the walls: hpfviz.field.guidance.add_ghosts)."""
    worst = np.inf
    for seed in range(12):
        sc, _ = layout(seed, seed % 5)
        try:
            sc.check_layout()
        except ValidationError:
            continue
        field = solve_field(sc)
        ring = field.free.copy()
        ring[1:-1, 1:-1] = False
        iy, ix = np.nonzero(ring)
        b = simulate_batch(sc, np.column_stack([(ix + 0.5) * H, (iy + 0.5) * H]),
                           [("kinematic", {"scaling": "unit", "a": 0.5})], field=field, duration=10.0, dt=0.01)
        worst = min(worst, b.min_clearance_m.min())
    assert worst > 0.0, worst


def test_the_property_can_fail():
    """The same check on an unsafe law: lightly damped dynamics overshoot into walls."""
    sc, _ = layout(3, 4)
    sc.check_layout()
    field = solve_field(sc)
    starts = free_cell_starts(field, stride=3)
    b = simulate_batch(sc, starts, [("linear-damping", {"B": 0.05, "K": 4.0})], field=field, duration=20.0, dt=0.01)
    assert b.collided.mean() > 0.2
    assert b.min_clearance_m.min() < -GRAZE_M
