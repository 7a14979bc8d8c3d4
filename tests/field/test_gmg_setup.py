"""The per-solve setup of the packed multigrid (hpfviz.field.gmg_setup): the one-pass encodes equal
the array expressions they stand for, also when they write over the arrays of another level, and a
sequence of solves whose hierarchies hand their arrays on equals the same solves in fresh arrays,
bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hpfviz.field import Grid, build_problem
from hpfviz.field import gmg as G
from hpfviz.field import gmg_fine as F
from hpfviz.field import gmg_setup as S


def encode_ref(u, cx, cy, dg):
    """Natural ``(ny, nx)`` codes (neighbour bits | diagonal << 4) and float32 1/diagonal, 0 off ``u``."""
    bits = [(cx[:, :-1] == 1), (cx[:, 1:] == 1), (cy[:-1, :] == 1), (cy[1:, :] == 1)]
    nb = sum(b.astype(np.int64) << q for q, b in enumerate(bits))
    diag = np.rint(dg).astype(np.int64) + sum(b.astype(np.int64) for b in bits)
    code = np.where(u, nb | (diag << 4), 0).astype(np.uint8)
    with np.errstate(divide="ignore"):
        inv = np.where(u & (diag > 0), (1.0 / np.maximum(diag, 1)), 0.0).astype(np.float32)
    return code, inv


def stencil_of(u, rng, p_cut=0.1, p_fixed=0.05):
    """A unit stencil over the unknowns ``u``: conductance 1 between two unknowns unless cut,
    integer couplings 0..3 to fixed cells / walls."""
    ny, nx = u.shape
    cx, cy = np.zeros((ny, nx + 1)), np.zeros((ny + 1, nx))
    cx[:, 1:-1] = (u[:, :-1] & u[:, 1:] & (rng.random((ny, nx - 1)) >= p_cut))
    cy[1:-1, :] = (u[:-1, :] & u[1:, :] & (rng.random((ny - 1, nx)) >= p_cut))
    dg = np.where(u & (rng.random((ny, nx)) < p_fixed), rng.integers(1, 4, (ny, nx)), 0).astype(float)
    return cx, cy, dg


masks = st.tuples(st.integers(2, 40), st.integers(2, 40), st.floats(0.0, 0.6), st.integers(0, 2**32 - 1))


@settings(max_examples=60, deadline=None)
@given(masks, st.integers(0, 2**32 - 1))
def test_encode_fine_writes_over_another_level(spec, seed2):
    ny, nx, p, seed = spec
    rng = np.random.default_rng(seed)
    u = rng.random((ny, nx)) >= p
    cx, cy, dg = stencil_of(u, rng)
    fine = F.PackedFine.build(u, cx, cy, dg)
    assert fine is not None
    code, inv = encode_ref(u, cx, cy, dg)
    assert np.array_equal(fine.code, fine.to_packed(code, np.float64).astype(np.uint8))
    assert np.array_equal(fine.D, fine.to_packed(inv, np.float32))
    # another level of the shape, built into the first one's arrays, equals its fresh build
    rng2 = np.random.default_rng(seed2)
    u2 = u ^ (rng2.random((ny, nx)) < rng2.random())
    cx2, cy2, dg2 = stencil_of(u2, rng2)
    fresh = F.PackedFine.build(u2, cx2, cy2, dg2)
    kept = F.PackedFine.build(u2, cx2, cy2, dg2, reuse=fine)
    assert fresh is not None and kept is not None and kept.code is fine.code
    assert np.array_equal(kept.code, fresh.code) and np.array_equal(kept.D, fresh.D)


def test_encode_fine_rejects_what_is_not_a_unit_stencil():
    rng = np.random.default_rng(3)
    u = rng.random((9, 12)) > 0.2
    cx, cy, dg = stencil_of(u, rng)
    assert F.PackedFine.build(u, cx, cy, dg) is not None
    for cx2, cy2, dg2 in ((cx * 0.5, cy, dg), (cx, cy, dg + 0.25 * u), (cx, cy, dg + 8.0 * u), (cx, cy, dg - u),
                          (cx, cy, np.where(u, np.nan, dg))):
        assert F.PackedFine.build(u, cx2, cy2, dg2) is None
    # off the unknowns nothing is checked
    assert F.PackedFine.build(u, cx, cy, np.where(u, dg, 0.5)) is not None


@settings(max_examples=40, deadline=None)
@given(masks, st.integers(0, 2**32 - 1))
def test_encode_last_is_the_level_packed(spec, seed2):
    """Byte conductances, ``Level.invd32`` and ``Level.diag`` of a coarse level (integer sums)."""
    ny, nx, p, seed = spec
    rng = np.random.default_rng(seed)
    arrays = None
    for r in (rng, np.random.default_rng(seed2)):  # the second level written over the first
        u = r.random((ny, nx)) >= p
        cx, cy, dg = stencil_of(u, r)
        lv = G.Level(u, cx * r.integers(1, 5), cy * 3, dg).coarsen() if min(ny, nx) >= 4 else G.Level(u, cx, cy, dg)
        if arrays is None:
            pk = F.PackedFine(lv.shape)
            arrays = np.zeros((4,) + pk.pshape, dtype=np.uint8), pk.zeros(np.float32), pk.zeros()
        C, D, Gd = arrays
        assert S.encode_last(lv.m, lv.cx, lv.cy, lv.dg, C, D, Gd)
        pk = F.PackedFine(lv.shape)
        with np.errstate(divide="ignore"):  # a random mask's isolated unknown has a zero diagonal
            invd32 = lv.invd32
        assert np.array_equal(D, pk.to_packed(invd32, np.float32)) and np.array_equal(Gd, pk.to_packed(lv.diag))
        for q, a in enumerate((lv.cx[:, :-1], lv.cx[:, 1:], lv.cy[:-1, :], lv.cy[1:, :])):
            assert np.array_equal(C[q], pk.to_packed(np.where(lv.m, a, 0.0)).astype(np.uint8))
    assert not S.encode_last(lv.m, lv.cx + 0.5, lv.cy, lv.dg, C, D, Gd)
    assert not S.encode_last(lv.m, lv.cx, lv.cy + 256.0, lv.dg, C, D, Gd)


def test_start_packs_the_guess_as_nan_to_num():
    rng = np.random.default_rng(5)
    u = rng.random((11, 14)) > 0.3
    x0, b = rng.standard_normal(u.shape), rng.standard_normal(u.shape)
    x0.flat[rng.choice(x0.size, 30, replace=False)] = rng.choice([np.nan, np.inf, -np.inf], 30)
    x0[0, :3] = -0.0
    fine = F.PackedFine(u.shape)
    B, X = fine.zeros(), fine.zeros()
    S.pack_start(b, x0, u, B, X)
    assert np.array_equal(B, fine.to_packed(np.where(u, b, 0.0)))
    ref = fine.to_packed(np.nan_to_num(np.where(u, x0, 0.0)))
    assert np.array_equal(X, ref) and np.array_equal(np.signbit(X), np.signbit(ref))
    R, R32 = fine.zeros(), fine.zeros(np.float32)
    S.residual32(B, X, R, R32)
    with np.errstate(over="ignore"):  # the guess's +-inf became +-1.8e308: float32 holds them as +-inf
        ref32 = (B - X).astype(np.float32)
    assert np.array_equal(R, B - X) and np.array_equal(R32, ref32)


def test_assemble_packed_is_the_natural_assembly():
    rng = np.random.default_rng(6)
    for shape in ((7, 9), (8, 8), (5, 12)):
        domain = rng.random(shape) > 0.2
        fixed = domain & (rng.random(shape) > 0.8)
        values, x = rng.standard_normal(shape), rng.standard_normal(shape)
        V = np.empty(shape)
        S.assemble_packed(F.PackedFine(shape).to_packed(x), domain, fixed, values, V)
        assert np.array_equal(V, np.where(domain, np.where(fixed, values, x), np.nan), equal_nan=True)


def coarsen_ref(m, dg, cx, cy):
    """Cell-by-cell accumulation into zeroed coarse arrays, in the fine row-major order."""
    ny, nx = m.shape
    Ny, Nx = (ny + 1) // 2, (nx + 1) // 2
    mc, dgc, cxc, cyc = np.zeros((Ny, Nx), bool), np.zeros((Ny, Nx)), np.zeros((Ny, Nx + 1)), np.zeros((Ny + 1, Nx))
    for j in range(ny):
        for i in range(nx):
            mc[j // 2, i // 2] |= m[j, i]
            dgc[j // 2, i // 2] += dg[j, i]
    for j in range(ny):
        for i in range(2, nx, 2):
            cxc[j // 2, i // 2] += cx[j, i]
    for j in range(2, ny, 2):
        for i in range(nx):
            cyc[j // 2, i // 2] += cy[j, i]
    return mc, dgc, cxc, cyc


@settings(max_examples=60, deadline=None)
@given(masks, st.booleans())
def test_coarsen_blocks_is_the_cell_by_cell_coarsening(spec, unit):
    """Bit for bit (signed zeros too), general conductances and couplings, and the leaky count."""
    ny, nx, p, seed = spec
    rng = np.random.default_rng(seed)
    m = rng.random((ny, nx)) >= p
    if unit:
        cx, cy, dg = stencil_of(m, rng, p_cut=0.3)
    else:
        cx, cy = rng.random((ny, nx + 1)) * (rng.random((ny, nx + 1)) > 0.3), rng.random((ny + 1, nx))
        dg = np.where(rng.random((ny, nx)) < 0.2, -0.0, rng.standard_normal((ny, nx)))
    lv = G.Level(m, cx, cy, dg)
    coarse, leaky = lv.coarsen_counted()
    for a, b in zip((coarse.m, coarse.dg, coarse.cx, coarse.cy), coarsen_ref(m, dg, cx, cy), strict=True):
        assert a.shape == b.shape and np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))
    assert leaky == lv.leaky_blocks()


def belief_problems(n: int, steps: int, seed: int, max_change: int):
    """A sequence of problems on an n x n room whose obstacle mask changes in 1..max_change
    random cells (random boxes) per step, with the start moving: a re-planner's solves."""
    rng = np.random.default_rng(seed)
    g = Grid(nx=n, ny=n, resolution=0.1)
    blocked = np.zeros((n, n), dtype=bool)
    blocked[n // 3, : 2 * n // 3] = True
    blocked[2 * n // 3, n // 3:] = True
    goal = ((n - 2.5) * 0.1, (n - 2.5) * 0.1)
    probs = []
    for t in range(steps):
        for _ in range(rng.integers(1, max_change + 1)):
            j, i = rng.integers(4, n - 4, 2)
            blocked[j : j + rng.integers(1, 3), i : i + rng.integers(1, 3)] ^= True
        start = (0.25 + 0.1 * (t % 5), 0.25)
        probs.append(build_problem(blocked.copy(), g, start, goal, terminal_radius=0.1)[0])
    return probs


@pytest.mark.parametrize("seed", [0, 1])
def test_solves_in_handed_on_arrays_equal_fresh_ones(monkeypatch, seed):
    """A HierarchyCache's solves (fine level, last level and CG vectors in the previous
    hierarchy's arrays) against the same solves with every array fresh: the same fields,
    iterations and residuals to the bit; every solve converged; a hierarchy that handed its
    arrays on still solves correctly (in its natural layout)."""
    probs = belief_problems(160, 14, seed, 12)
    kept, fresh = G.HierarchyCache(), G.HierarchyCache()
    x_prev = None
    handed = 0
    for prob in probs:
        old = kept.take()
        V1, e1 = G.solve_gmg_problem(prob, x_prev, cache=kept)
        with monkeypatch.context() as mp:
            mp.setattr(G.GMG, "_take_fine", staticmethod(lambda old: None))
            mp.setattr(G.GMG, "_take_last", staticmethod(lambda old: None))
            V2, e2 = G.solve_gmg_problem(prob, x_prev, cache=fresh)
        assert e1["residual"] <= 1e-10
        assert all(e1[k] == e2[k] for k in ("iterations", "residual", "levels", "reused"))  # type: ignore[literal-required]
        assert np.array_equal(V1, V2, equal_nan=True)
        if old is not None and kept.gmg is not None and kept.gmg is not old:
            handed += old.fine is None
            m = old.levels[0].m
            rhs = np.where(m, np.random.default_rng(1).standard_normal(m.shape), 0.0)
            x, _, res = G.pcg(old, rhs, None, 1e-10)  # its own operator, in the natural layout
            A, _ = old.levels[0].matrix()
            assert res <= 1e-10
            assert np.linalg.norm(A @ x[m] - rhs[m]) <= 1e-9 * np.linalg.norm(rhs[m])
        x_prev = np.where(np.isfinite(V1), V1, 0.0)
    assert handed > 0
    assert kept.reused > 0
