"""Leak-free graph aggregation below the grid levels (hpfviz.field.gmg_graph)."""

import numpy as np
import pytest
import scipy.sparse as sp

from hpfviz.field import build_problem, solve
from hpfviz.field import gmg as G
from hpfviz.field import gmg_graph as GG


def test_a_block_split_by_a_wall_gives_two_aggregates():
    # four cells in one 2x2 block: (0,0)-(0,1) coupled, (1,0)-(1,1) coupled, no coupling between rows
    A = sp.csr_matrix(np.array([[2.0, -1, 0, 0], [-1, 2, 0, 0], [0, 0, 2, -1], [0, 0, -1, 2]]))
    pos = np.array([[0, 0], [0, 1], [1, 0], [1, 1]])
    agg, cpos = GG.aggregate(A, pos)
    assert agg[0] == agg[1] and agg[2] == agg[3] and agg[0] != agg[2]
    assert (cpos == 0).all()
    A2 = A.tolil()
    A2[1, 3] = A2[3, 1] = -1.0  # a coupling through the block joins them
    agg2, _ = GG.aggregate(A2.tocsr(), pos)
    assert len(set(agg2)) == 1


def maze(n=160):
    import json

    from hpfviz.scenario import load_scenario, parse_scenario

    d = json.loads(load_scenario("maze").model_dump_json())
    d["world"]["resolution"] = d["world"]["height"] / n
    return parse_scenario(json.dumps(d))


def test_aggregates_are_connected_and_stay_in_their_block():
    sc = maze()
    prob, _, _ = build_problem(sc.occupancy(), sc.grid(), sc.start, sc.goal)
    A, b, idx = prob.system()
    jj, ii = np.nonzero(idx >= 0)
    agg, _ = GG.aggregate(A, np.stack([jj, ii], axis=1))
    for a in np.unique(agg)[:: max(1, len(np.unique(agg)) // 300)]:
        members = np.flatnonzero(agg == a)
        assert len({(jj[m] // 2, ii[m] // 2) for m in members}) == 1  # one parent block
        sub = A[members][:, members]
        ncomp, _ = sp.csgraph.connected_components(sub != 0, directed=False)
        assert ncomp == 1  # never joins two sides of a wall


# the last graph level: a dense inverse under W-cycles over several levels, a sparse LDL^T factor
# under W-cycles, and (the default at these sizes) one level solved by its LDL^T factor
EXACT = [(GG.DENSE_MAX, 2), (800, 2), (GG.EXACT_MAX, 1)]


@pytest.mark.parametrize("exact_max,levels", EXACT)
@pytest.mark.parametrize("bc", ["neumann", "dirichlet"])
def test_graph_levels_solve_a_maze(monkeypatch, bc, exact_max, levels):
    """With the exact coarse LU disabled, the graph levels carry the hierarchy down to an exact
    solve; the answer equals the direct solve and iterations stay low."""
    monkeypatch.setattr(G, "MAX_COARSE_LU", 0)
    monkeypatch.setattr(GG, "EXACT_MAX", exact_max)
    sc = maze()
    blocked = sc.occupancy()
    ref = solve(blocked, sc.grid(), sc.start, sc.goal, bc=bc, method="direct", flatness="none")
    prob, _, _ = build_problem(blocked, sc.grid(), sc.start, sc.goal, bc=bc)
    u, cx, cy, dg, rhs = prob.stencil()
    gm = G.GMG(G.Level(u, cx, cy, dg))
    assert gm.graph is not None and gm.sizes[-1] <= exact_max and len(gm.graph.levels) >= levels
    assert (gm.graph.inv is not None) == (gm.sizes[-1] <= GG.DENSE_MAX)
    x, it, res = G.pcg(gm, rhs, None, 1e-11)
    assert res <= 1e-11 and it <= 25
    f = solve(blocked, sc.grid(), sc.start, sc.goal, bc=bc, method="gmg", tol=1e-12, flatness="none")
    assert np.nanmax(np.abs(f.potential - ref.potential)) <= 1e-8


def sensed_belief(n=128, duration=6.0):
    """The belief mask at the last re-plan of a short lidar run in the paper room at n x n (thin
    oblique staircase walls), with the problem its re-solve poses: ``(scenario, mask, start)``."""
    import json

    from hpfviz.scenario import load_scenario, parse_scenario
    from hpfviz.sensing import OCCUPIED, replay
    from hpfviz.sim import simulate

    d = json.loads(load_scenario("paper-room").model_dump_json())
    h = d["world"]["width"] / n
    d["world"]["resolution"] = h
    d["field"]["inflate"] = 1.5 * h
    d["sensor"] = {"kind": "lidar", "range": 3.0, "rays": 180, "rate_hz": 10.0}
    sc = parse_scenario(json.dumps(d))
    r = simulate(sc, "kinematic", {"scaling": "unit", "a": 0.5}, duration=duration)
    t = r.history.replan_times[-1]
    mask = replay(r.history.belief_shape, r.history.diffs, until=t) == OCCUPIED
    p = r.positions[int(np.searchsorted(r.t, t))]
    return sc, mask, (float(p[0]), float(p[1]))


@pytest.fixture(scope="module")
def belief():
    return sensed_belief()


def graph_hierarchies(monkeypatch, belief, exact_max, levels):
    """GMG hierarchies whose last grid level goes to graph levels (``levels`` or more of them,
    down to ``exact_max`` unknowns): the maze and a sensed belief."""
    from hpfviz.field.replan import plan_mask

    monkeypatch.setattr(G, "MAX_COARSE_LU", 0)
    monkeypatch.setattr(GG, "EXACT_MAX", exact_max)
    sc = maze()
    prob, _, _ = build_problem(sc.occupancy(), sc.grid(), sc.start, sc.goal)
    out = {"maze": (prob, G.GMG(G.Level(*prob.stencil()[:4])))}
    sc, mask, start = belief
    grid, radius = sc.grid(), sc.terminal_radius()
    prob, _, _ = build_problem(plan_mask(mask, grid, start, tuple(sc.goal), radius), grid, start, tuple(sc.goal),
                               terminal_radius=radius)
    out["belief"] = (prob, G.GMG(G.Level(*prob.stencil()[:4])))
    for gm in (v[1] for v in out.values()):
        assert gm.graph is not None and len(gm.graph.levels) >= levels
    return out


@pytest.mark.parametrize("exact_max,levels", EXACT)
def test_the_compiled_w_cycle_equals_the_reference_cycle(monkeypatch, belief, exact_max, levels):
    rng = np.random.default_rng(7)
    for name, (_, gm) in graph_hierarchies(monkeypatch, belief, exact_max, levels).items():
        g = gm.graph
        for gamma, nu in ((GG.GAMMA, g.nu), (1, 2), (3, 1)):
            g.gamma, g.nu = gamma, nu
            for k in range(len(g.levels)):
                for _ in range(3):
                    b = rng.standard_normal(g.levels[k].n)
                    keep = b.copy()
                    got = g.cycle(b, k).copy()
                    ref = g.cycle_reference(b, k)
                    assert np.array_equal(b, keep)  # the right-hand side is read, not written
                    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref)), (name, gamma, nu, k)
                    g.rhs(k)[:] = b  # in place (as the grid level restricts into it): the same answer
                    assert np.max(np.abs(g.cycle(g.rhs(k), k) - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("exact_max,levels", EXACT)
def test_the_compiled_w_cycle_is_symmetric_and_positive_definite(monkeypatch, belief, exact_max, levels):
    """It preconditions CG: <C a, b> = <a, C b> and <C a, a> > 0."""
    rng = np.random.default_rng(3)
    for _, gm in graph_hierarchies(monkeypatch, belief, exact_max, levels).values():
        g = gm.graph
        a, b = rng.standard_normal((2, g.levels[0].n))
        ca = g.cycle(a).copy()
        cb = g.cycle(b).copy()
        assert abs(ca @ b - a @ cb) <= 1e-11 * np.linalg.norm(ca) * np.linalg.norm(b)
        assert ca @ a > 0 and cb @ b > 0


@pytest.mark.parametrize("exact_max,levels", EXACT)
def test_graph_level_solves_of_a_sensed_belief_equal_a_direct_solve(monkeypatch, belief, exact_max, levels):
    import scipy.sparse.linalg as spla

    prob, gm = graph_hierarchies(monkeypatch, belief, exact_max, levels)["belief"]
    u, cx, cy, dg, rhs = prob.stencil()
    x, it, res = G.pcg(gm, rhs, None, 1e-10)
    assert res <= 1e-10
    A, b, idx = prob.system()
    ref = spla.spsolve(A.tocsc(), b)
    assert np.max(np.abs(x[idx >= 0] - ref[idx[idx >= 0]])) <= 1e-7


def test_the_ldl_factor_solves_its_matrix():
    """The last level's factor is an exact solve, and the same operator as scipy's triangular solves."""
    sc = maze()
    prob, _, _ = build_problem(sc.occupancy(), sc.grid(), sc.start, sc.goal)
    A, _, _ = prob.system()
    fac = GG.ldl_factor(A)
    rng = np.random.default_rng(1)
    b = rng.standard_normal(A.shape[0])
    x, y = np.empty_like(b), np.empty_like(b)
    GG._ldl_solve(*fac, b, x, y)
    assert np.linalg.norm(A @ x - b) <= 1e-9 * np.linalg.norm(b)
    ref = GG.ldl_solve_reference(fac, b)
    assert np.max(np.abs(x - ref)) <= 1e-12 * np.max(np.abs(ref))
