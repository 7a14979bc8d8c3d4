"""OMPL planners: seeded, bounded by the budget, valid under the shared check, failures as statuses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hpfviz.field.geometry import Rect
from hpfviz.planners import plan
from hpfviz.planners.workspace import Workspace

pytest.importorskip("ompl")


def _walls():
    # two walls with offset gaps: a path must zig-zag
    shapes = [Rect(3, 0, 0.5, 7), Rect(6, 3, 0.5, 7)]
    return Workspace.from_shapes(shapes, 10, 10, np.zeros((10, 10), bool), 1.0)


@pytest.mark.parametrize("method", ["rrt-connect", "rrt*", "prm"])
def test_paths_are_valid_and_seeded(method):
    ws = _walls()
    a = plan(ws, (1, 1), (9, 9), method, time_budget=0.3, seed=3)
    b = plan(ws, (1, 1), (9, 9), method, time_budget=0.3, seed=3)
    assert a.success and a.status == "solved"
    assert ws.path_valid(a.path) and np.allclose(a.path[0], (1, 1)) and np.allclose(a.path[-1], (9, 9))
    assert a.path_length >= math.dist((1, 1), (9, 9))
    assert a.min_clearance_m > 0
    # RRT* refines for the whole budget (how far it gets depends on the machine's speed), and
    # OMPL's PRM grows its roadmap in a second thread while it looks for a solution: both are
    # seeded but not reproducible
    if method == "rrt-connect":
        assert np.array_equal(a.path, b.path)
        c = plan(ws, (1, 1), (9, 9), method, time_budget=0.3, seed=4)
        assert not np.array_equal(a.path, c.path)


def test_rrt_star_uses_its_budget_and_improves_on_rrt_connect():
    ws = _walls()
    star = plan(ws, (1, 1), (9, 9), "rrt*", time_budget=0.5, seed=1)
    assert 0.45 <= star.plan_time_s <= 1.0
    conn = [plan(ws, (1, 1), (9, 9), "rrt-connect", time_budget=0.5, seed=s) for s in range(5)]
    assert all(c.plan_time_s < 0.45 for c in conn)  # stops at the first solution
    assert star.path_length < np.median([c.path_length for c in conn])


def test_failures_are_statuses():
    # the goal sits in a closed box: no planner can reach it, none raises
    ws = Workspace.from_shapes([Rect(6, 6, 3, 0.2), Rect(6, 8.8, 3, 0.2), Rect(6, 6, 0.2, 3), Rect(8.8, 6, 0.2, 3)],
                               10, 10, np.zeros((10, 10), bool), 1.0)
    for m in ("rrt-connect", "prm"):
        r = plan(ws, (1, 1), (7.5, 7.5), m, time_budget=0.1)
        assert not r.success and r.status in ("timeout", "approximate") and r.path is None
    assert plan(ws, (6.1, 7), (1, 1), "rrt-connect", time_budget=0.1).status == "invalid start"
