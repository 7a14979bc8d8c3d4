"""The start and goal singularities of the Neumann field (eq. 1) and the outer border.

Start: the V = 1 disk is a source, so every neighbour's descent points away from it; the start
cells carry the outflow direction (``solve(..., start_outflow=True)``), so a robot at rest at
the start moves toward the goal from its first steps.
"""

import numpy as np
import pytest

import hpfviz
from hpfviz.field import solve_field
from hpfviz.sim import simulate


def empty_room(h):
    sc = hpfviz.load_scenario("empty")
    sc.world.resolution = h
    return sc


@pytest.mark.parametrize("h", [0.1, 0.2, 0.25, 0.5])
@pytest.mark.parametrize("controller", ["nadf", "kinematic"])
def test_start_moves_toward_goal(h, controller):
    sc = empty_room(h)
    field = solve_field(sc, start_outflow=True)
    r = simulate(sc, controller, {"K": 2.0, "scaling": "raw"}, field=field, duration=60.0)
    d = np.linalg.norm(r.states[:, :2] - np.asarray(sc.goal), axis=1)
    assert np.all(np.diff(d[:50]) < 0), "moved away from the goal in the first steps"
    assert r.status != "collided"
    if h <= 0.25:
        assert r.status == "reached"


@pytest.mark.parametrize("offset", [(-0.3, -0.3), (0.45, -0.2), (0.0, 0.0), (-0.1, 0.4)])
def test_start_point_samples_outflow_direction(offset):
    """At the start point, wherever it lies in its cell, ``guidance()`` and the compiled
    simulator's sampler point toward the goal (a start cell's own RT0 field would have a
    stagnation point inside it: the source cells carry the launch vector instead)."""
    from hpfviz.field.sampling import sample_rt

    sc = empty_room(0.25)
    h = sc.world.resolution
    sc.start = [(8.5 + offset[0]) * h, (8.5 + offset[1]) * h]
    field = solve_field(sc, start_outflow=True)
    to_goal = np.asarray(sc.goal) - np.asarray(sc.start)
    for g in (np.array(sample_rt(field.faces, 1.0 / h, *sc.start)), field.guidance([sc.start])[0]):
        assert g @ to_goal > 0.9 * np.linalg.norm(g) * np.linalg.norm(to_goal)


def test_default_field_unchanged_at_a_centred_start():
    """A start at a cell centre keeps its single cell and its solved vector (paper room)."""
    sc = hpfviz.load_scenario("empty")
    sc.world.resolution = 0.5
    sc.start = [2.25, 2.25]
    a, b = solve_field(sc), solve_field(sc, start_outflow=True)
    assert np.array_equal(a.start_cells, b.start_cells)
    assert np.allclose(a.descent, b.descent, rtol=0, atol=1e-12)


@pytest.mark.parametrize("start", [(3.355, 0.51), (3.054, 1.115), (2.623, 3.053), (2.729, 1.444)])
def test_default_field_sends_nadf_from_any_start_to_the_goal(start):
    """The outflow start is the default: from these off-centre starts of the empty room the
    singular start sent NADF away first (paths 1.7-2.3x the straight line) or into a wall (the
    first two)."""
    sc = hpfviz.load_scenario("empty")
    sc.start = list(start)
    field = solve_field(sc)
    r = simulate(sc, "nadf", field=field, duration=60.0)
    assert r.status == "reached" and not r.metrics["collided"]
    straight = float(np.linalg.norm(np.subtract(sc.goal, sc.start)))
    assert r.metrics["path_length_m"] < 1.35 * straight  # measured 1.17-1.26 (singular start: 1.7-2.3)
