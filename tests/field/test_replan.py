"""Re-solves on a changing mask (hpfviz.field.replan): the reused multigrid hierarchy must give the
field a cold solve of the same mask gives, to the solver tolerance."""

from __future__ import annotations

import numpy as np
import pytest

from hpfviz.field import gmg as G
from hpfviz.field.engine import solve
from hpfviz.field.grid import Grid
from hpfviz.field.problem import build_problem
from hpfviz.field.replan import Replanner, plan_mask

N = 144
GRID = Grid(nx=N, ny=N, resolution=0.1)
GOAL = (13.05, 13.05)


def staircase(blocked: np.ndarray, j0: int, i0: int, length: int, step: int = 1) -> None:
    """A one-cell staircase wall going up and right (4-connected, so it blocks): the thin oblique
    walls a sensor's belief draws, whose 2 x 2 blocks leak at the coarse levels."""
    j, i = j0, i0
    for _ in range(length):
        blocked[j, i] = blocked[j, i + 1] = True
        j, i = j + 1, i + step


def discoveries() -> list[tuple[np.ndarray, tuple[float, float]]]:
    """Masks that grow wall by wall, with a robot that moves between re-plans."""
    blocked = np.zeros((N, N), dtype=bool)
    out = []
    walls = [(10, 30, 60), (70, 20, 50), (30, 80, 40), (90, 70, 40), (5, 100, 30)]
    for k, (j0, i0, length) in enumerate(walls):
        for part in range(3):  # a wall is seen a third at a time
            staircase(blocked, j0 + part * length // 3, i0 + part * length // 3, length // 3)
            start = (1.05 + 0.3 * (3 * k + part), 1.05 + 0.1 * (3 * k + part))
            out.append((blocked.copy(), start))
    return out


def reference_on(grid: Grid, mask: np.ndarray, start: tuple[float, float], goal: tuple[float, float],
                 radius: float) -> np.ndarray:
    """The potential of a direct solve of the mask the re-planner solves."""
    f = solve(plan_mask(mask, grid, start, goal, radius), grid, start, goal, terminal_radius=radius,
              method="direct", flatness="none")
    return f.potential


def reference(mask: np.ndarray, start: tuple[float, float], radius: float) -> np.ndarray:
    return reference_on(GRID, mask, start, GOAL, radius)


@pytest.mark.parametrize("max_lu", [G.MAX_COARSE_LU, 0])  # the coarse level as an LU, as graph levels
def test_re_solves_with_a_reused_hierarchy_equal_cold_solves(monkeypatch, max_lu):
    monkeypatch.setattr(G, "MAX_COARSE_LU", max_lu)
    seq = discoveries()
    radius = 0.05
    mask0, start0 = seq[0]
    first = solve(plan_mask(mask0, GRID, start0, GOAL, radius), GRID, start0, GOAL, terminal_radius=radius)
    rp = Replanner(first, mask=mask0, flatness="none")
    reused = 0
    for mask, start in seq[1:]:
        r = rp.resolve(mask, start)
        assert r.field is not None
        info = r.field.info
        assert info.residual <= 1e-10  # the same tolerance as a cold solve, never a looser one
        reused += info.reused_factor
        ref = reference(mask, start, radius)
        dom = np.isfinite(ref)
        assert np.array_equal(dom, np.isfinite(r.field.potential))
        assert np.max(np.abs(r.field.potential[dom] - ref[dom])) <= 1e-7
    assert reused >= len(seq) // 2  # the reuse path is what was tested
    assert rp.hierarchy.built >= 1


def test_a_stale_coarse_solve_is_still_a_preconditioner_cg_converges_with(monkeypatch):
    """Even a coarse solve built for a very different mask (forced here) leaves the V-cycle
    symmetric positive definite: CG reaches the tolerance and the fresh hierarchy's answer."""
    monkeypatch.setattr(G, "STALE_CHANGE", 1.0)
    empty = np.zeros((N, N), dtype=bool)
    walls = empty.copy()
    for j0 in range(10, 130, 24):
        staircase(walls, j0, 5, 12, step=3)
    walls[60:84, 60:84] = True  # whole cells of the coarsest level leave the mask
    probs = []
    for mask in (empty, walls):
        prob, _, _ = build_problem(mask, GRID, (1.05, 1.05), GOAL, terminal_radius=0.05)
        probs.append(prob.stencil())
    old = G.GMG(G.Level(*probs[0][:4]))
    u, cx, cy, dg, rhs = probs[1]
    fresh = G.GMG(G.Level(u, cx, cy, dg))
    stale = G.GMG(G.Level(u, cx, cy, dg), reuse=old)
    assert stale.reused_coarse and not fresh.reused_coarse
    x1, _, res1 = G.pcg(fresh, rhs, None, 1e-11)
    x2, it2, res2 = G.pcg(stale, rhs, None, 1e-11)
    assert res1 <= 1e-11 and res2 <= 1e-11 and it2 < 200
    assert np.max(np.abs(x1 - x2)[u]) <= 1e-8


def test_a_hierarchy_whose_reuse_slows_cg_is_rebuilt(monkeypatch):
    """After a reused solve that needed more than STALE_EXTRA extra iterations, the next builds afresh."""
    seq = discoveries()
    monkeypatch.setattr(G, "STALE_EXTRA", -1)  # any reused solve counts as slowed down
    cache = G.HierarchyCache()
    flags = []
    for mask, start in seq[:6]:
        prob, _, _ = build_problem(plan_mask(mask, GRID, start, GOAL, 0.05), GRID, start, GOAL, terminal_radius=0.05)
        _, extra = G.solve_gmg_problem(prob, cache=cache)
        flags.append(extra["reused"])
    assert flags == [False, True, False, True, False, True]
    assert (cache.built, cache.reused) == (3, 3)


def test_a_single_level_hierarchy_never_reuses_its_exact_solve():
    """Below ``COARSEST`` cells the exact solve is the whole preconditioner: a stale one is only
    semi-definite (cells it does not know get no correction), so every re-solve builds its own."""
    n = 30
    grid = Grid(nx=n, ny=n, resolution=0.1)
    goal = (2.75, 2.75)
    blocked = np.zeros((n, n), dtype=bool)
    first = solve(blocked, grid, (0.25, 0.25), goal, terminal_radius=0.05)
    rp = Replanner(first, mask=blocked, flatness="none")
    for k in range(6):
        blocked[5 + 3 * k, 2:12 + k] = True
        start = (0.25 + 0.2 * k, 0.25 + 0.1 * k)
        r = rp.resolve(blocked.copy(), start)
        assert r.field is not None and not r.field.info.reused_factor
        ref = reference_on(grid, blocked, start, goal, 0.05)
        dom = np.isfinite(ref)
        assert np.max(np.abs(r.field.potential[dom] - ref[dom])) <= 1e-7


def kept_source_reference(mask: np.ndarray, robot: tuple[float, float], source: tuple[float, float],
                          radius: float) -> np.ndarray:
    """A direct solve of what a ``source="start"`` re-plan solves: the robot's and the source's
    own cells cleared, V = 1 at the source."""
    m = plan_mask(plan_mask(mask, GRID, robot, GOAL, radius), GRID, source, GOAL, radius)
    return solve(m, GRID, source, GOAL, terminal_radius=radius, method="direct", flatness="none").potential


def test_a_kept_source_re_solve_is_the_solve_from_the_start_and_takes_fewer_iterations():
    seq = discoveries()
    radius = 0.05
    mask0, start0 = seq[0]
    first = solve(plan_mask(mask0, GRID, start0, GOAL, radius), GRID, start0, GOAL, terminal_radius=radius)
    kept = Replanner(first, mask=mask0, source="start", flatness="none")
    moved = Replanner(first, mask=mask0, flatness="none")
    its = {"start": 0, "robot": 0}
    for mask, robot in seq[1:]:
        r = kept.resolve(mask, robot)
        assert r.field is not None and r.field.start == start0
        assert r.field.info.residual <= 1e-10
        ref = kept_source_reference(mask, robot, start0, radius)
        dom = np.isfinite(ref)
        assert np.array_equal(dom, np.isfinite(r.field.potential))
        assert np.max(np.abs(r.field.potential[dom] - ref[dom])) <= 1e-7
        its["start"] += r.field.info.iterations
        m = moved.resolve(mask, robot)
        assert m.field is not None and m.field.start == robot
        its["robot"] += m.field.info.iterations
    assert its["start"] < its["robot"], its


def test_a_kept_source_cut_off_from_the_goal_moves_to_the_robot_and_is_kept_there():
    radius = 0.05
    start, robot = (1.05, 7.05), (7.05, 7.05)
    blocked = np.zeros((N, N), dtype=bool)
    first = solve(blocked, GRID, start, GOAL, terminal_radius=radius)
    rp = Replanner(first, mask=blocked, source="start", flatness="none")
    r = rp.resolve(blocked, robot)
    assert r.field is not None and r.field.start == start
    walled = blocked.copy()
    walled[:, 40] = True  # a wall between the start (column 10) and the robot (column 70)
    r = rp.resolve(walled, robot)
    assert r.field is not None and r.field.start == robot
    ref = reference(walled, robot, radius)
    dom = np.isfinite(ref)
    assert np.max(np.abs(r.field.potential[dom] - ref[dom])) <= 1e-7
    again = walled.copy()
    again[0, 0] = True
    r = rp.resolve(again, (7.55, 7.05))
    assert r.field is not None and r.field.start == robot  # kept where it moved to, not following the robot


def test_an_unknown_source_policy_is_refused():
    from hpfviz.errors import UserError

    first = solve(np.zeros((N, N), dtype=bool), GRID, (1.05, 1.05), GOAL, terminal_radius=0.05)
    with pytest.raises(UserError, match="source must be one of robot, start"):
        Replanner(first, source="goal")
