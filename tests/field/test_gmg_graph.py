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


@pytest.mark.parametrize("bc", ["neumann", "dirichlet"])
def test_graph_levels_solve_a_maze(monkeypatch, bc):
    """With the exact coarse LU disabled, the graph levels carry the hierarchy down to a dense
    solve; the answer equals the direct solve and iterations stay low."""
    monkeypatch.setattr(G, "MAX_COARSE_LU", 0)
    sc = maze()
    blocked = sc.occupancy()
    ref = solve(blocked, sc.grid(), sc.start, sc.goal, bc=bc, method="direct", flatness="none")
    prob, _, _ = build_problem(blocked, sc.grid(), sc.start, sc.goal, bc=bc)
    u, cx, cy, dg, rhs = prob.stencil()
    gm = G.GMG(G.Level(u, cx, cy, dg))
    assert gm.graph is not None and gm.sizes[-1] <= GG.DENSE_MAX and len(gm.graph.levels) >= 2
    x, it, res = G.pcg(gm, rhs, None, 1e-11)
    assert res <= 1e-11 and it <= 25
    f = solve(blocked, sc.grid(), sc.start, sc.goal, bc=bc, method="gmg", tol=1e-12, flatness="none")
    assert np.nanmax(np.abs(f.potential - ref.potential)) <= 1e-8
