"""The flatness remedy's fast path (method="auto": multigrid for large nested sub-problems, cached
LU factors for small ones) against its direct path (a fresh sparse LU per sub-problem), on the
maze preset and on a sensed run's belief with the source beside the goal."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hpfviz.field import flatness as FL
from hpfviz.field.engine import solve
from hpfviz.field.replan import Replanner, plan_mask
from hpfviz.field.sampling import face_flux
from hpfviz.scenario import load_scenario, parse_scenario

REL = 1e-9  # of the scale of the level a face was taken from


def raw_faces(f):
    prob = f.problem
    return face_flux(f.potential, prob.domain, prob.cx, prob.cy, f.grid.resolution, prob.wall_c, prob.wall_value)


def assert_close_per_level(direct, fast, h):
    """Faces of the two remedies agree to ``REL`` of the scale of the level each was taken from
    (the larger of the two paths' levels, where a cell on the resolution threshold went to
    different levels), and both used the same number of levels."""
    assert fast[2] == direct[2]
    for k in (0, 1):
        scale = np.maximum(direct[3 + k], fast[3 + k]) / h
        err = np.abs(fast[k] - direct[k]) / scale
        assert np.all(np.isfinite(fast[k]))
        assert err.max() <= REL, (k, err.max())


class Spy:
    """Counts the nested multigrid solves and their residuals."""

    def __init__(self, monkeypatch):
        self.residuals: list[float] = []
        inner = FL.solve_gmg_problem

        def spy(*a, **kw):
            V, extra = inner(*a, **kw)
            self.residuals.append(extra["residual"])
            return V, extra

        monkeypatch.setattr(FL, "solve_gmg_problem", spy)


@pytest.mark.parametrize("bc", ["neumann", "dirichlet"])
def test_fast_remedy_equals_the_direct_one_on_the_maze(monkeypatch, bc):
    sc = load_scenario("maze")
    f = solve(sc.occupancy(), sc.grid(), tuple(sc.start), tuple(sc.goal), bc=bc, method="direct", flatness="none")
    Fx, Fy = raw_faces(f)
    direct = FL.remedy(f.problem, f.potential, Fx, Fy, method="direct")
    assert direct[2] >= 5  # deeply nested: the data of the deep levels are far below 1e-38
    monkeypatch.setattr(FL, "GMG_MIN", 300)  # the maze's regions are small: send most to multigrid
    spy = Spy(monkeypatch)
    cache = FL.RemedyCache()
    fast = FL.remedy(f.problem, f.potential, Fx, Fy, method="auto", cache=cache)
    assert len(spy.residuals) >= 5 and max(spy.residuals) <= FL.SUB_TOL
    assert_close_per_level(direct, fast, sc.world.resolution)
    # again, with every small factor taken from the cache: the result does not depend on it
    misses = cache.misses
    again = FL.remedy(f.problem, f.potential, Fx, Fy, method="auto", cache=cache)
    assert cache.misses == misses and cache.hits > 0
    uncached = FL.remedy(f.problem, f.potential, Fx, Fy, method="auto")
    for k in range(5):
        np.testing.assert_array_equal(again[k], fast[k])
        np.testing.assert_array_equal(uncached[k], fast[k])


@pytest.fixture(scope="module")
def belief():
    """A 192^2 paper room's belief after 15 s of a lidar-sensed run, with the goal and a start
    0.3 m from it: a quarter of the room is then flat below THETA and one nested region."""
    from hpfviz import limits
    from hpfviz.sensing import OCCUPIED, replay
    from hpfviz.sim import simulate

    d = json.loads(load_scenario("paper-room").model_dump_json())
    n = 192
    h = d["world"]["width"] / n
    d["world"]["resolution"] = h
    d["field"]["inflate"] = 1.5 * h
    d["sensor"] = {"kind": "lidar", "range": 3.0, "rays": 180, "rate_hz": 10.0}
    limits.MAX_CELLS = max(limits.MAX_CELLS, n * n)
    sc = parse_scenario(json.dumps(d))
    r = simulate(sc, "kinematic", {"scaling": "unit", "a": 0.5}, duration=15.0)
    mask = replay(r.history.belief_shape, r.history.diffs) == OCCUPIED
    goal = (float(sc.goal[0]), float(sc.goal[1]))
    return mask, sc.grid(), goal, sc.terminal_radius(), (goal[0] - 0.25, goal[1] - 0.15)


def test_fast_remedy_equals_the_direct_one_on_a_sensed_mask_near_the_goal(monkeypatch, belief):
    mask, grid, goal, radius, start = belief
    assert mask.any()
    f = solve(plan_mask(mask, grid, start, goal, radius), grid, start, goal, terminal_radius=radius,
              flatness="none")
    Fx, Fy = raw_faces(f)
    direct = FL.remedy(f.problem, f.potential, Fx, Fy, method="direct")
    spy = Spy(monkeypatch)
    fast = FL.remedy(f.problem, f.potential, Fx, Fy, method="auto", cache=FL.RemedyCache())
    # the first nested region holds most of the room and goes to multigrid, to the remedy's tolerance
    assert len(spy.residuals) >= 1 and max(spy.residuals) <= FL.SUB_TOL
    assert (direct[3] < 1).mean() > 0.2  # a fifth of the faces or more come from nested levels
    assert_close_per_level(direct, fast, grid.resolution)


def test_replanner_keeps_the_remedy_cache_and_its_faces_match_the_direct_remedy(belief):
    mask, grid, goal, radius, start = belief
    first = solve(plan_mask(mask, grid, start, goal, radius), grid, start, goal, terminal_radius=radius)
    rp = Replanner(first, mask=mask)
    for k in range(3):  # the robot creeps toward the goal: the same geometry, new source cells
        p = (start[0] + 0.04 * k, start[1] + 0.03 * k)
        new = rp.resolve(mask, p).field
        assert new is not None and new.stats.remedy_levels >= 1
        ref = solve(plan_mask(mask, grid, p, goal, radius), grid, p, goal, terminal_radius=radius, flatness="none")
        Fx, Fy = raw_faces(ref)
        direct = FL.remedy(ref.problem, ref.potential, Fx, Fy, method="direct")
        fast = FL.remedy(ref.problem, ref.potential, Fx, Fy, method="auto", cache=rp.remedy)
        assert_close_per_level(direct, fast, grid.resolution)
    assert rp.remedy.hits > 0 and rp.remedy.factors


def test_a_cached_factor_gives_the_fresh_lu_solution_bit_for_bit():
    rng = np.random.default_rng(3)
    from hpfviz.field.grid import Grid
    from hpfviz.field.problem import Problem, interior_faces

    dom = rng.random((30, 40)) < 0.8
    fixed = dom & (rng.random(dom.shape) < 0.1)
    fx, fy = interior_faces(dom)
    cache = FL.RemedyCache()
    tight = FL.RemedyCache(max_nnz=1)  # room for one factor: the latest
    for wall_c in (0.0, 1.0):
        for _ in range(3):  # new data, the same geometry: one factor
            vals = np.where(fixed, rng.standard_normal(dom.shape) * 1e-40, 0.0)
            sub = Problem(grid=Grid(nx=40, ny=30, resolution=0.1), domain=dom, fixed=fixed, values=vals,
                          cx=fx * 1.0, cy=fy * 1.0, wall_c=wall_c, wall_value=2e-40)
            fast = FL._solve_sub(sub, int(sub.unknown.sum()), 1e-40, np.zeros(dom.shape), "auto", cache)
            fresh = FL._solve_sub(sub, int(sub.unknown.sum()), 1e-40, np.zeros(dom.shape), "direct", None)
            np.testing.assert_array_equal(fast, fresh)
            tight_solve = FL._solve_sub(sub, int(sub.unknown.sum()), 1e-40, np.zeros(dom.shape), "auto", tight)
            np.testing.assert_array_equal(tight_solve, fresh)
    assert cache.misses == 2 and cache.hits == 4 and len(cache.factors) == 2
    assert cache.nnz == sum(lu.L.nnz + lu.U.nnz for lu in cache.factors.values())
    assert len(tight.factors) == 1 and tight.misses == 2 and tight.hits == 4
    assert tight.nnz == sum(lu.L.nnz + lu.U.nnz for lu in tight.factors.values())


def escape_reference(Fx, Fy, D, ring, gy0, gx0):
    """The escape flow written with array operations (the compiled kernel must match it)."""
    by, bx = D.shape
    fx = Fx[gy0 : gy0 + by, gx0 : gx0 + bx + 1]
    fy = Fy[gy0 : gy0 + by + 1, gx0 : gx0 + bx]
    mags = np.concatenate([np.abs(fx[:, 1:][ring]), np.abs(fx[:, :-1][ring]), np.abs(fy[1:, :][ring]),
                           np.abs(fy[:-1, :][ring])])
    m = FL.ESCAPE_FRACTION * float(mags.max()) if mags.size else 0.0
    if m == 0.0:
        return
    region = D | ring
    dist = np.full(D.shape, np.inf)
    FL._ring_distance(D, ring, dist)
    with np.errstate(invalid="ignore"):
        step_x = np.sign(dist[:, :-1] - dist[:, 1:])
        step_y = np.sign(dist[:-1, :] - dist[1:, :])
    both = region[:, 1:] & region[:, :-1] & (D[:, 1:] | D[:, :-1])
    fx[:, 1:-1] = np.where(both, m * np.nan_to_num(step_x), fx[:, 1:-1])
    both = region[1:, :] & region[:-1, :] & (D[1:, :] | D[:-1, :])
    fy[1:-1, :] = np.where(both, m * np.nan_to_num(step_y), fy[1:-1, :])


def test_the_compiled_escape_flow_matches_its_array_form():
    rng = np.random.default_rng(11)
    for trial in range(30):
        ny, nx = rng.integers(3, 25, size=2)
        domain = rng.random((ny, nx)) < 0.75
        D = domain & (rng.random(domain.shape) < 0.6)
        ring = FL._ring(D, domain)
        Fx, Fy = rng.standard_normal((ny + 4, nx + 5)), rng.standard_normal((ny + 5, nx + 4))
        if trial % 5 == 0:
            Fx[:], Fy[:] = 0.0, 0.0  # no flux on the ring: nothing to escape along
        ref_x, ref_y = Fx.copy(), Fy.copy()
        escape_reference(ref_x, ref_y, D, ring, 2, 1)
        FL._escape_flow(Fx, Fy, D, ring, 2, 1)
        np.testing.assert_array_equal(Fx, ref_x)
        np.testing.assert_array_equal(Fy, ref_y)


def test_the_compiled_resolved_cells_match_the_face_differences():
    from hpfviz.field.problem import interior_faces
    from hpfviz.field.sampling import face_differences

    rng = np.random.default_rng(2)
    for trial in range(40):
        ny, nx = rng.integers(2, 30, size=2)
        region = rng.random((ny, nx)) < 0.8
        fx, fy = interior_faces(rng.random((ny, nx)) < 0.9)  # conductances also to cells off the region
        cx, cy = fx * rng.uniform(0.5, 2.0, fx.shape), fy * rng.uniform(0.5, 2.0, fy.shape)
        scale = 10.0 ** rng.uniform(-40, 0)
        W = scale * (0.3 + FL.THETA * rng.standard_normal((ny, nx)))  # differences near the threshold
        W[~region] = np.nan if trial % 2 else 5.0  # never read off the region
        wall_c, wall_value = (0.0, 1.0) if trial % 3 else (1.0, 0.3 * scale * (1 + FL.THETA))
        dx, dy = face_differences(W, region, cx, cy, wall_c, wall_value)
        s = np.maximum.reduce([np.abs(dx[:, 1:]), np.abs(dx[:, :-1]), np.abs(dy[1:, :]), np.abs(dy[:-1, :])])
        expect = region & (s >= FL.THETA * scale)
        got = FL.resolved_cells(W, region, cx, cy, wall_c, wall_value, scale)
        assert 0 < expect.sum() < region.sum() or trial % 3 == 0
        np.testing.assert_array_equal(got, expect)
