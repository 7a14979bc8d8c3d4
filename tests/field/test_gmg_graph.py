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


# -- the packed last grid level (hpfviz.field.gmg_last) and the compiled first graph level
# (hpfviz.field.gmg_coarse): the natural level and the sparse-matrix setup they replace, to the bit

def _hierarchy_pairs(monkeypatch, belief):
    """``(name, problem, packed last level, natural last level)`` over graph levels: the maze at
    160 (fine + last level, odd sides), at 320 (a packed level in between) and a sensed belief."""
    from hpfviz.field.replan import plan_mask

    monkeypatch.setattr(G, "MAX_COARSE_LU", 0)
    probs = {}
    for n in (160, 320):
        sc = maze(n)
        probs[f"maze {n}"], _, _ = build_problem(sc.occupancy(), sc.grid(), sc.start, sc.goal)
    sc, mask, start = belief
    grid, radius = sc.grid(), sc.terminal_radius()
    probs["belief"], _, _ = build_problem(plan_mask(mask, grid, start, tuple(sc.goal), radius), grid, start,
                                          tuple(sc.goal), terminal_radius=radius)
    out = []
    for name, prob in probs.items():
        lv = G.Level(*prob.stencil()[:4])
        packed, natural = G.GMG(lv), G.GMG(G.Level(*prob.stencil()[:4]), packed_last=False)
        assert packed.last is not None and natural.last is None and packed.graph is not None
        assert packed.fine is not None and natural.fine is not None
        out.append((name, prob, packed, natural))
    assert len(out[1][2].packed_levels) == 1  # maze 320: fine, one packed level, the last level
    return out


def _bits(a):
    return np.ascontiguousarray(a).view(np.uint8)


def test_the_packed_last_level_cycle_is_the_natural_one_to_the_bit(monkeypatch, belief):
    rng = np.random.default_rng(11)
    for name, _, packed, natural in _hierarchy_pairs(monkeypatch, belief):
        k = len(packed.levels) - 1
        lv = packed.levels[k]
        for _ in range(3):  # the last level's own cycle, from its natural right-hand side
            b = np.where(lv.m, rng.standard_normal(lv.shape), 0.0)
            b[lv.m & (rng.random(lv.shape) < 0.05)] = -0.0  # signed zeros: the sweep from zero keeps them as b + 0
            got = packed.vcycle(b, k).copy()
            ref = natural.vcycle(b, k)
            assert np.abs(ref).max() > 0 and np.array_equal(_bits(got), _bits(ref)), name
        u = packed.levels[0].m
        for _ in range(3):  # the whole preconditioner from the fine level
            B32 = packed.fine.to_packed(np.where(u, rng.standard_normal(u.shape), 0.0), np.float32)
            got = packed.fine.vcycle(packed, B32).copy()
            ref = natural.fine.vcycle(natural, B32)
            assert np.array_equal(_bits(got), _bits(ref)), name


def test_solves_with_the_packed_last_level_are_the_natural_ones(monkeypatch, belief):
    """Fresh and with a reused (stale) coarse solve: the same iterates, iterations and answer,
    which is the direct solve's."""
    import scipy.sparse.linalg as spla

    for name, prob, packed, natural in _hierarchy_pairs(monkeypatch, belief):
        u, cx, cy, dg, rhs = prob.stencil()
        xp, itp, resp = G.pcg(packed, rhs, None, 1e-10)
        xn, itn, resn = G.pcg(natural, rhs, None, 1e-10)
        assert resp <= 1e-10 and itp == itn and resp == resn and np.array_equal(xp, xn), name
        A, b, idx = prob.system()
        ref = spla.spsolve(A.tocsc(), b)
        assert np.max(np.abs(xp[idx >= 0] - ref[idx[idx >= 0]])) <= 1e-7
        # a few more cells fixed at 0 (as a discovered obstacle): the coarse solve is reused
        dg2 = dg.copy()
        jj, ii = np.nonzero(u)
        pick = np.random.default_rng(2).choice(len(jj), 40, replace=False)
        dg2[jj[pick], ii[pick]] += 1.0
        p2 = G.GMG(G.Level(u, cx, cy, dg2), reuse=packed)
        n2 = G.GMG(G.Level(u, cx, cy, dg2), reuse=natural, packed_last=False)
        assert p2.reused_coarse and n2.reused_coarse and p2.last is not None
        xp, itp, resp = G.pcg(p2, rhs, xn, 1e-10)
        xn2, itn, resn = G.pcg(n2, rhs, xn, 1e-10)
        assert resp <= 1e-10 and itp == itn and np.array_equal(xp, xn2), name


def _sparse_first_level(last):
    """The first graph level by the sparse-matrix path: aggregates of the level's matrix and
    scipy's Galerkin product."""
    A, _ = last.matrix()
    A = A.tocsr()
    n = A.shape[0]
    jj, ii = np.nonzero(last.m)
    agg, cpos = GG.aggregate(A, np.stack([jj, ii], axis=1))
    P = sp.csr_matrix((np.ones(n), (np.arange(n), agg)), shape=(n, int(agg.max()) + 1))
    agg2d = np.full(last.shape, -1, dtype=np.int64)
    agg2d[last.m] = agg
    return (P.T @ A @ P).tocsr(), cpos, agg2d


def test_the_compiled_first_graph_level_equals_the_sparse_products(monkeypatch, belief):
    from hpfviz.field.gmg_coarse import first_graph_level

    levels = [packed.levels[-1] for _, _, packed, _ in _hierarchy_pairs(monkeypatch, belief)]
    rng = np.random.default_rng(5)
    for _ in range(4):  # random masks: many blocks split in two, three or four
        m = rng.random((37, 46)) < 0.7
        cx = np.zeros((37, 47))
        cy = np.zeros((38, 46))
        cx[:, 1:-1] = (m[:, 1:] & m[:, :-1]) * rng.integers(0, 3, (37, 45))
        cy[1:-1, :] = (m[1:, :] & m[:-1, :]) * rng.integers(0, 3, (36, 46))
        levels.append(G.Level(m, cx, cy, np.where(m, rng.integers(1, 3, m.shape), 0)))
    for lv in levels:
        A, cpos, agg, keys = first_graph_level(lv.m, lv.cx, lv.cy, lv.diag)
        first = np.full(A.shape[0], lv.m.size)
        np.minimum.at(first, agg[lv.m], np.flatnonzero(lv.m.ravel()))
        assert np.array_equal(keys, first)  # each aggregate's first cell (ascending)
        Ar, cposr, aggr = _sparse_first_level(lv)
        assert A.shape == Ar.shape and A.has_sorted_indices and Ar.has_sorted_indices
        for a, b in ((A.indptr, Ar.indptr), (A.indices, Ar.indices), (A.data, Ar.data), (cpos, cposr), (agg, aggr)):
            assert np.array_equal(a, b)
        assert A.shape[0] < np.count_nonzero(lv.m)
    half = levels[0]  # non-integer conductances: the sparse path
    assert first_graph_level(half.m, 0.5 * half.cx, 0.5 * half.cy, half.diag) is None


def test_the_ldl_factor_keeps_the_strict_lower_part_of_superlus_l():
    from hpfviz.field.solvers import spd_lu

    sc = maze()
    prob, _, _ = build_problem(sc.occupancy(), sc.grid(), sc.start, sc.goal)
    A, _, _ = prob.system()
    lu = spd_lu(sp.csc_matrix(A))
    L = sp.csc_matrix(sp.tril(lu.L, k=-1))
    L.sort_indices()
    perm, Lp, Li, Lx, dinv = GG.ldl_factor(A)
    assert np.array_equal(perm, lu.perm_r) and np.array_equal(dinv, 1.0 / lu.U.diagonal())
    assert np.array_equal(Lp, L.indptr) and np.array_equal(Li, L.indices) and np.array_equal(Lx, L.data)
    assert Li.size > A.shape[0]  # fill beyond the matrix's own lower part


@pytest.mark.parametrize("first", [0, 1])
def test_the_last_levels_sweep_from_zero_is_the_general_sweep_to_the_bit(monkeypatch, belief, first):
    """Whatever the iterate held, signed zeros included (``-0.0`` right-hand sides give ``+0.0``)."""
    from hpfviz.field import gmg_fine as F
    from hpfviz.field import gmg_last as L

    rng = np.random.default_rng(8)
    for _, _, packed, _ in _hierarchy_pairs(monkeypatch, belief):
        pl = packed.last
        lv = packed.levels[-1]
        b = np.where(lv.m, rng.standard_normal(lv.shape), 0.0)
        b[lv.m & (rng.random(lv.shape) < 0.3)] = -0.0
        B = np.zeros(pl.pshape)
        F.pack(b, B)
        ref = np.zeros(pl.pshape)
        F.sweep_g(ref, B, pl.C, pl.D, first)
        X = np.zeros(pl.pshape)
        F.pack(rng.standard_normal(lv.shape) - 2.0, X)
        L.sweep64_from_zero(X, B, pl.C, pl.D, first)
        assert np.array_equal(_bits(X), _bits(ref)) and np.abs(ref).max() > 0


# -- a rebuild's factor in the previous build's elimination order (hpfviz.field.gmg_ldl)

def test_the_compiled_ldl_in_superlus_order_is_superlus_factor_to_round_off():
    from hpfviz.field import gmg_ldl as GL

    sc = maze()
    prob, _, _ = build_problem(sc.occupancy(), sc.grid(), sc.start, sc.goal)
    A, _, _ = prob.system()
    A = sp.csr_matrix(A)
    ref = GG.ldl_factor(A)
    fac = GL.ldl_ordered(A, ref[0])
    assert np.array_equal(fac[0], ref[0]) and np.array_equal(fac[1], ref[1]) and np.array_equal(fac[2], ref[2])
    assert np.max(np.abs(fac[3] - ref[3])) <= 1e-12 * np.max(np.abs(ref[3]))
    assert np.max(np.abs(fac[4] / ref[4] - 1.0)) <= 1e-12
    b = np.random.default_rng(3).standard_normal(A.shape[0])
    x, y = np.empty_like(b), np.empty_like(b)
    GG._ldl_solve(*fac, b, x, y)
    assert np.linalg.norm(A @ x - b) <= 1e-10 * np.linalg.norm(b)
    # any order gives an exact factor (more fill); an indefinite matrix is refused
    perm = np.random.default_rng(4).permutation(A.shape[0])
    fac = GL.ldl_ordered(A, perm)
    GG._ldl_solve(*fac, b, x, y)
    assert np.linalg.norm(A @ x - b) <= 1e-9 * np.linalg.norm(b) and fac[2].size > ref[2].size
    with pytest.raises(ValueError):
        GL.ldl_ordered(sp.csr_matrix(A - 10.0 * sp.eye(A.shape[0])), ref[0])


def test_a_mapped_order_keeps_the_kept_unknowns_ranks():
    from hpfviz.field import gmg_ldl as GL

    A = sp.csr_matrix(sp.diags([-np.ones(5), 2.5 * np.ones(6), -np.ones(5)], [-1, 0, 1]))
    old_keys = np.array([10, 20, 30, 40, 50])
    old_perm = np.array([4, 0, 3, 1, 2])  # unknown -> position
    keys = np.array([10, 20, 25, 30, 40, 50])  # 25 is new; its neighbours are 20 (rank 0) and 30 (rank 3)
    perm = GL.mapped_order(A, keys, old_keys, old_perm)
    assert sorted(perm) == list(range(6))
    order = np.argsort(perm)  # position -> unknown
    assert list(keys[order]) == [25, 20, 40, 50, 30, 10]  # kept ranks, the new one just before its earliest neighbour


def test_a_rebuild_takes_the_previous_order_and_solves_as_superlus_factor(monkeypatch, belief):
    """A few more cells fixed (a discovered obstacle): the hinted rebuild's factor has the fill of
    the order it descends from, and CG takes the iterations of a SuperLU build to the same answer."""
    superlu = GG.ldl_factor
    for name, prob, packed, _ in _hierarchy_pairs(monkeypatch, belief):
        u, cx, cy, dg, rhs = prob.stencil()
        if len(packed.graph.levels) != 1:  # only a single graph level is factored in a hinted order
            continue
        m2 = u.copy()
        jj, ii = np.nonzero(u)
        pick = np.random.default_rng(1).choice(len(jj), 30, replace=False)
        m2[jj[pick], ii[pick]] = False  # 30 unknowns leave: their neighbours couple to a fixed cell
        dg2 = dg.copy()
        cx2, cy2 = cx.copy(), cy.copy()
        for j, i in zip(jj[pick], ii[pick], strict=True):
            for jn, i_n, face in ((j, i - 1, (cx2, j, i)), (j, i + 1, (cx2, j, i + 1)), (j - 1, i, (cy2, j, i)),
                                  (j + 1, i, (cy2, j + 1, i))):
                arr, fj, fi = face
                if 0 <= jn < u.shape[0] and 0 <= i_n < u.shape[1] and m2[jn, i_n] and arr[fj, fi] != 0:
                    dg2[jn, i_n] += arr[fj, fi]
                arr[fj, fi] = 0.0
        dg2[~m2] = 0.0
        calls = []
        monkeypatch.setattr(GG, "ldl_factor", lambda A, calls=calls: calls.append(A.shape[0]) or superlu(A))
        hinted = G.GMG(G.Level(m2, cx2, cy2, dg2), hint=packed.graph)
        assert not calls, name  # no SuperLU factor in a hinted rebuild
        fresh = G.GMG(G.Level(m2, cx2, cy2, dg2))
        assert calls == [fresh.graph.levels[0].n]
        fac, ref = hinted.graph.factor, fresh.graph.factor
        assert fac is not None and ref is not None and hinted.graph.fill == packed.graph.fill
        assert fac[2].size <= 1.05 * packed.graph.fill * hinted.graph.levels[0].n
        xh, ith, resh = G.pcg(hinted, rhs * m2, None, 1e-10)
        xf, itf, resf = G.pcg(fresh, rhs * m2, None, 1e-10)
        assert resh <= 1e-10 and abs(ith - itf) <= 1, name
        assert np.max(np.abs(xh - xf)[m2]) <= 1e-8 * np.max(np.abs(xf))


def test_the_ldl_solve_by_rows_is_the_column_solve_to_the_bit():
    sc = maze()
    prob, _, _ = build_problem(sc.occupancy(), sc.grid(), sc.start, sc.goal)
    A, _, _ = prob.system()
    fac = GG.ldl_factor(A)
    rows = GG._rows_of(*fac[1:4])
    L = sp.csc_matrix((fac[3], fac[2], fac[1]), shape=A.shape).tocsr()
    L.sort_indices()
    assert np.array_equal(rows[0], L.indptr) and np.array_equal(rows[1], L.indices) and np.array_equal(rows[2], L.data)
    rng = np.random.default_rng(9)
    for _ in range(3):
        b = rng.standard_normal(A.shape[0])
        x, y, x2, y2 = (np.empty_like(b) for _ in range(4))
        GG._ldl_solve(*fac, b, x, y)
        GG._ldl_solve_rows(fac[0], *rows, *fac[1:], b, x2, y2)
        assert np.array_equal(x.view(np.uint8), x2.view(np.uint8))


def test_mapped_orders_go_back_to_superlu_after_a_chain(monkeypatch, belief):
    from hpfviz.field import gmg_ldl as GL

    _, prob, packed, _ = _hierarchy_pairs(monkeypatch, belief)[2]  # the belief: one graph level
    lv = G.Level(*prob.stencil()[:4])
    superlu = GG.ldl_factor
    calls = []
    monkeypatch.setattr(GG, "ldl_factor", lambda A: calls.append(1) or superlu(A))
    g = packed.graph
    chain = []
    for _ in range(2 * GL.MAX_CHAIN + 2):
        g = G.GMG(lv, hint=g).graph
        chain.append(g.chain)
    assert chain == [*range(1, GL.MAX_CHAIN + 1), 0] * 2 and len(calls) == 2
