"""NAHPF directional constraints (paper Fig. 3): the path obeys the one-way lane."""

import numpy as np
import pytest

from hpfviz.field import solve_field
from hpfviz.scenario import load_scenario


@pytest.fixture(scope="module")
def oneway():
    return load_scenario("nahpf-oneway")


def lane_travel(path, region):
    """Displacements ``(K, 2)`` of the path segments whose midpoint lies in the region."""
    mid = 0.5 * (path[1:] + path[:-1])
    inside = ((mid[:, 0] >= region.x) & (mid[:, 0] <= region.x + region.w)
              & (mid[:, 1] >= region.y) & (mid[:, 1] <= region.y + region.h))
    return np.diff(path, axis=0)[inside]


@pytest.mark.parametrize("bc", ["neumann", "dirichlet"])
def test_paths_obey_the_lane_direction(oneway, bc):
    lane = oneway.field.regions[0]
    d = np.array([np.cos(np.deg2rad(lane.direction_deg)), np.sin(np.deg2rad(lane.direction_deg))])
    free = solve_field(oneway, bc=bc, regions=())
    path_free = free.trace()
    # without the constraint the shortest way east is the wide lower corridor, against the lane
    assert (lane_travel(path_free, lane) @ d < 0).sum() > 20
    f = solve_field(oneway, bc=bc)
    assert f.info.nahpf_iterations >= 2
    path = f.trace()
    assert np.linalg.norm(path[-1] - np.array(oneway.goal)) <= f.goal_radius()
    inside = lane_travel(path, lane)
    assert np.all(inside @ d >= -1e-9)  # never travels against the permitted direction
    assert path[:, 1].max() > 4.5  # it takes the upper corridor instead


def test_nahpf_conductance_is_penalised_only_against_the_direction(oneway):
    f = solve_field(oneway, method="direct")
    prob = f.problem
    lane = oneway.field.regions[0]
    h = oneway.world.resolution
    j = int((lane.y + 0.5 * lane.h) / h)
    i = int((lane.x + 0.5 * lane.w) / h)
    V = f.potential
    c = prob.cx[j, i]  # face between (j, i-1) and (j, i)
    flows_east = V[j, i - 1] > V[j, i]
    assert flows_east  # the current still tries to go east through the lane...
    assert c < 0.1  # ...but the face conducts at most ~1/strength of it (after under-relaxation)
    # faces outside every region keep the isotropic conductance of eq. 1
    assert prob.cx[int(5.5 / h), int(1.0 / h)] == 1.0


def test_fixed_point_is_consistent(oneway):
    """At convergence the conductances reproduce themselves from the solution's sign pattern."""
    from hpfviz.field.nahpf import conductances, region_face_masks

    f = solve_field(oneway, method="direct")
    prob = f.problem
    cx, cy = conductances(f.potential, prob.domain, region_face_masks(prob.grid, oneway.field.regions))
    fx, fy = prob.cx > 0, prob.cy > 0
    assert np.max(np.abs(cx * fx - prob.cx)) < 0.05 and np.max(np.abs(cy * fy - prob.cy)) < 0.05
