"""The flatness remedy on first use (hpfviz.field.deferred): the deferred field, once applied, is
the remedied field bit for bit, and outside ``touched`` the raw field already is."""

from __future__ import annotations

import numpy as np
import pytest

from hpfviz.field import solve_field
from hpfviz.field.deferred import defer, remedied, unresolved
from hpfviz.field.engine import solve
from hpfviz.field.grid import Grid
from hpfviz.field.replan import Replanner, plan_mask
from hpfviz.scenario import load_scenario


def dipole_room():
    """A 96 x 96 room with two side rooms behind narrow doors and the source two cells from the
    goal: the far field is flat below THETA almost everywhere (the case of a robot near its goal)."""
    grid = Grid(nx=96, ny=96, resolution=0.1)
    blocked = np.zeros((96, 96), dtype=bool)
    blocked[:, 30] = True
    blocked[44:47, 30] = False  # a door into the west room
    blocked[60, 30:] = True
    blocked[60, 70:72] = False  # a door into the north room
    goal, start = (5.05, 3.05), (5.25, 3.05)
    return grid, blocked, start, goal


def fields(grid, blocked, start, goal, radius=0.05):
    mask = plan_mask(blocked, grid, start, goal, radius)
    full = solve(mask, grid, start, goal, terminal_radius=radius)
    raw = solve(mask, grid, start, goal, terminal_radius=radius, flatness="none")
    return full, raw


def assert_same_field(a, b):
    for name in ("faces", "descent", "potential"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.stats == b.stats
    assert a.equilibrium == b.equilibrium


@pytest.fixture(scope="module")
def cases():
    maze = load_scenario("maze")
    return {"dipole": fields(*dipole_room()),
            "maze": (solve_field(maze), solve_field(maze, flatness="none"))}


@pytest.mark.parametrize("case", ["dipole", "maze"])
def test_the_applied_remedy_is_the_remedied_solve(cases, case):
    full, raw = cases[case]
    assert full.stats.remedy_levels >= 1
    assert_same_field(remedied(raw), full)
    d = defer(raw)
    assert_same_field(d.apply(), full)


@pytest.mark.parametrize("case", ["dipole", "maze"])
def test_guidance_outside_touched_is_already_the_remedied_guidance(cases, case):
    full, raw = cases[case]
    touched = defer(raw).touched
    assert touched is not None
    changed = np.any(raw.faces != full.faces, axis=2)
    assert changed.any()  # the remedy does change the faces ...
    assert not (changed & ~touched).any()  # ... only inside touched
    # and touched is the unresolved set and no more than MARGIN cells around it
    D = unresolved(raw)
    assert D.any() and (touched & D).sum() == D.sum()
    assert touched.sum() < D.sum() + 7 * 7 * max(1, int(np.count_nonzero(D)))


def test_a_remedy_that_reaches_the_terminals_is_applied_at_once(cases, monkeypatch):
    import hpfviz.field.deferred as deferred

    _, raw = cases["dipole"]
    d = defer(raw)
    assert d.pending and not (d.touched & (raw.start_cells | raw.goal_cells)).any()
    monkeypatch.setattr(deferred, "MARGIN", 200)  # the reach now covers the terminals
    d = defer(raw)
    assert d.touched.all() and not d.pending
    assert_same_field(d.apply(), cases["dipole"][0])


def test_nothing_to_remedy_leaves_nothing_pending():
    grid = Grid(nx=32, ny=32, resolution=0.1)
    blocked = np.zeros((32, 32), dtype=bool)
    full, raw = fields(grid, blocked, (0.55, 1.55), (2.55, 1.65))
    d = defer(raw)
    assert d.touched is None and not d.pending and d.apply() is raw
    assert_same_field(raw, full)


def test_the_replanner_hands_out_the_remedied_field():
    grid, blocked, start, goal = dipole_room()
    first = solve(plan_mask(blocked, grid, (0.55, 0.55), goal, 0.05), grid, (0.55, 0.55), goal, terminal_radius=0.05)
    rp = Replanner(first, mask=blocked)
    more = blocked.copy()
    more[10:14, 50] = True
    r = rp.resolve(more, start, defer_remedy=True)
    assert r.deferred is not None and r.deferred.pending and r.field is r.deferred.raw
    reference = solve(plan_mask(more, grid, start, goal, 0.05), grid, start, goal, terminal_radius=0.05,
                      warm=first, hierarchy=None)
    full = rp.field  # reading the field applies the pending remedy
    assert not r.deferred.pending and full.stats.remedy_levels >= 1
    np.testing.assert_allclose(full.potential, reference.potential, rtol=0, atol=1e-8, equal_nan=True)
    assert_same_field(full, remedied(r.field))
    # without defer_remedy the field comes remedied
    r2 = rp.resolve(blocked, start)
    assert r2.deferred is None and r2.field.stats.remedy_levels >= 1
