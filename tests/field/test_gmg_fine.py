"""The packed single-precision fine level of the multigrid (hpfviz.field.gmg_fine) against the
general natural-layout kernels it replaces, on odd-sized cluttered layouts."""

import numpy as np
import pytest

from hpfviz.field import Grid, build_problem
from hpfviz.field import gmg as G
from hpfviz.field import gmg_fine as F


def layout(ny=53, nx=71, bc="neumann", seed=0, p=0.18):
    """A cluttered layout with odd sides (the packed rows then differ in length): random single
    blocked cells with probability ``p`` plus random boxes."""
    rng = np.random.default_rng(seed)
    b = rng.random((ny, nx)) < p
    for _ in range(12):
        j, i = rng.integers(0, ny - 8), rng.integers(0, nx - 8)
        b[j : j + rng.integers(2, 8), i : i + rng.integers(2, 8)] = True
    b[:3, :3] = b[-3:, -3:] = False
    g = Grid(nx=nx, ny=ny, resolution=0.1)
    prob, _, _ = build_problem(b, g, (0.15, 0.15), ((nx - 1.5) * 0.1, (ny - 1.5) * 0.1), bc=bc)
    return prob


# the array-expression reference of the packed codes (gmg_fine builds them in one compiled pass)
LUT = np.array([0.0, 1.0, 1 / 2, 1 / 3, 1 / 4, 1 / 5, 1 / 6, 1 / 7], dtype=np.float32)


def unit_stencil(u, cx, cy, dg) -> bool:
    """True when the stencil fits one byte per cell (conductances 0/1, integer diagonal <= 7)."""
    if not (np.all((cx == 0) | (cx == 1)) and np.all((cy == 0) | (cy == 1))):
        return False
    deg = (cx[:, :-1] > 0).astype(np.int64) + (cx[:, 1:] > 0) + (cy[:-1, :] > 0) + (cy[1:, :] > 0)
    d = dg[u]
    return bool(np.all((d == np.rint(d)) & (d >= 0) & (d + deg[u] <= 7)))


def encode(u, cx, cy, dg) -> np.ndarray:
    """Natural ``(ny, nx)`` uint8 codes: neighbour bits | diagonal << 4 (0 off the unknowns)."""
    nb = ((cx[:, :-1] > 0) * 1 + (cx[:, 1:] > 0) * 2 + (cy[:-1, :] > 0) * 4 + (cy[1:, :] > 0) * 8).astype(np.uint8)
    deg = (cx[:, :-1] > 0).astype(np.int64) + (cx[:, 1:] > 0) + (cy[:-1, :] > 0) + (cy[1:, :] > 0)
    diag = np.rint(dg).astype(np.int64) + deg
    return np.where(u, nb | (diag << 4).astype(np.uint8), 0).astype(np.uint8)


@pytest.fixture(params=["neumann", "dirichlet"])
def stencil(request):
    return layout(bc=request.param).stencil()


def test_pack_unpack_round_trip():
    a = np.arange(7 * 9, dtype=float).reshape(7, 9)
    fine = F.PackedFine((7, 9))
    p = fine.to_packed(a)
    assert p.shape == (2, 9, 7)
    assert np.array_equal(fine.to_natural(p), a)
    assert p.sum() == a.sum()  # every cell lands in exactly one slot
    # colour of (j, i) is (i + j) % 2, packed column i // 2
    assert p[1, 1 + 2, 1 + 3] == a[2, 7] and p[0, 1 + 3, 1 + 2] == a[3, 5]


def test_codes_hold_the_stencil(stencil):
    u, cx, cy, dg, _ = stencil
    assert unit_stencil(u, cx, cy, dg)
    code = encode(u, cx, cy, dg)
    lv = G.Level(u, cx, cy, dg)
    assert np.array_equal(code >> 4, np.rint(lv.diag).astype(np.uint8))
    assert np.array_equal((code & 1) > 0, cx[:, :-1] > 0) and np.array_equal((code & 8) > 0, cy[1:, :] > 0)
    assert not unit_stencil(u, cx * 0.5, cy, dg)  # NAHPF-like conductances keep the general path
    built = F.PackedFine.build(u, cx, cy, dg)
    ref_code = np.zeros_like(built.code)
    F.pack(code, ref_code)
    assert np.array_equal(built.code, ref_code) and np.array_equal(built.D, LUT[ref_code >> 4])
    assert F.PackedFine.build(u, cx * 0.5, cy, dg) is None
    assert F.PackedFine.build(u, cx, cy, dg + 0.25 * u) is None
    assert G.GMG(G.Level(u, 0.5 * cx, 0.5 * cy, dg)).fine is None


def test_packed_operator_equals_the_natural_stencil(stencil):
    u, cx, cy, dg, _ = stencil
    fine = F.PackedFine.build(u, cx, cy, dg)
    lv = G.Level(u, cx, cy, dg)
    v = np.where(u, np.random.default_rng(1).standard_normal(u.shape), 0.0)
    vp = np.zeros((u.shape[0] + 2, u.shape[1] + 2))
    vp[1:-1, 1:-1] = v
    ref = np.empty(u.shape)
    G._apply(vp, ref, lv.cx, lv.cy, lv.diag)
    P = fine.to_packed(v)
    Q = fine.zeros()
    pq = F.apply_dot(P, Q, fine.code)
    assert np.allclose(fine.to_natural(Q), ref, rtol=0, atol=1e-12)
    assert pq == pytest.approx(float(np.vdot(v, ref)), rel=1e-12)


@pytest.mark.parametrize("first", [0, 1])
def test_packed_sweep_and_restriction_equal_the_natural_ones(stencil, first):
    u, cx, cy, dg, _ = stencil
    fine = F.PackedFine.build(u, cx, cy, dg)
    lv = G.Level(u, cx, cy, dg)
    rng = np.random.default_rng(2)
    b = np.where(u, rng.standard_normal(u.shape), 0.0)
    vp = np.zeros((u.shape[0] + 2, u.shape[1] + 2))
    X = fine.zeros(np.float32)
    B = fine.to_packed(b, np.float32)
    for _ in range(2):
        G._rb_sweep(vp, b, lv.cx, lv.cy, lv.invd, first)
        F.sweep(X, B, fine.code, fine.D, first)
    assert np.allclose(fine.to_natural(X), vp[1:-1, 1:-1], rtol=0, atol=1e-5 * np.abs(vp).max())
    coarse = lv.coarsen()
    rc_ref, rc = np.zeros(coarse.shape), np.zeros(coarse.shape)
    G._residual_restrict(vp, b, lv.cx, lv.cy, lv.diag, rc_ref)
    F.residual_restrict(X, B, fine.code, rc)
    assert np.allclose(rc, rc_ref, rtol=0, atol=1e-4 * np.abs(rc_ref).max())
    ep = np.zeros((coarse.shape[0] + 2, coarse.shape[1] + 2))
    ep[1:-1, 1:-1] = rng.standard_normal(coarse.shape)
    G._prolong_add(vp, ep, lv.m, 1.8)
    F.prolong_add(X, ep, fine.D, 1.8)
    assert np.allclose(fine.to_natural(X), vp[1:-1, 1:-1], rtol=0, atol=1e-5 * np.abs(vp).max())


@pytest.mark.parametrize("bc", ["neumann", "dirichlet"])
def test_packed_pcg_matches_the_general_path(bc):
    prob = layout(ny=151, nx=203, bc=bc, seed=3, p=0.0)  # > COARSEST cells: a real hierarchy
    u, cx, cy, dg, rhs = prob.stencil()
    packed = G.GMG(G.Level(u, cx, cy, dg))
    general = G.GMG(G.Level(u, cx, cy, dg), packed=False)
    assert packed.fine is not None and general.fine is None and len(packed.levels) > 1
    xp, itp, resp = G.pcg(packed, rhs, None, 1e-11)
    xg, itg, resg = G.pcg(general, rhs, None, 1e-11)
    assert resp <= 1e-11 and resg <= 1e-11  # single-precision preconditioner, double-precision answer
    assert itp <= itg + 2
    assert np.max(np.abs(xp - xg)[u]) <= 1e-9
    A, b, idx = prob.system()
    assert np.linalg.norm(b - A @ xp[idx >= 0]) <= 1e-10 * np.linalg.norm(b)


@pytest.mark.parametrize("first", [0, 1])
@pytest.mark.parametrize("scale", [1.0, 0.7])
def test_packed_coarse_level_equals_the_natural_one(stencil, first, scale):
    """Intermediate levels (conductances sums of fine ones: small integers held in bytes for eq. 1,
    float32 for NAHPF-like ones) in the packed layout."""
    u, cx, cy, dg, _ = stencil
    lv = G.Level(u, scale * cx, scale * cy, dg).coarsen()
    pl = F.PackedLevel(lv)
    assert pl.C.dtype == (np.uint8 if scale == 1.0 else np.float32)
    assert np.array_equal(pl.G, F.PackedFine(lv.shape).to_packed(lv.diag, np.float32))
    assert np.array_equal(pl.D, F.PackedFine(lv.shape).to_packed(lv.invd, np.float32))
    rng = np.random.default_rng(4)
    b = np.where(lv.m, rng.standard_normal(lv.shape), 0.0)
    vp = np.zeros((lv.shape[0] + 2, lv.shape[1] + 2))
    X = np.zeros(pl.pshape, np.float32)
    B = np.zeros(pl.pshape, np.float32)
    F.pack(b, B)
    for _ in range(2):
        G._rb_sweep(vp, b, lv.cx, lv.cy, lv.invd, first)
        F.sweep_g(X, B, pl.C, pl.D, first)
    out = np.empty(lv.shape, np.float32)
    F.unpack(X, out)
    assert np.allclose(out, vp[1:-1, 1:-1], rtol=0, atol=1e-5 * np.abs(vp).max())
    coarse = lv.coarsen()
    rc_ref, rc = np.zeros(coarse.shape), np.zeros(coarse.shape)
    G._residual_restrict(vp, b, lv.cx, lv.cy, lv.diag, rc_ref)
    F.residual_restrict_g(X, B, pl.C, pl.G, rc)
    assert np.allclose(rc, rc_ref, rtol=0, atol=1e-4 * np.abs(rc_ref).max())
    if scale == 1.0:  # the byte conductances give the very arithmetic of float32 ones
        X32 = np.zeros_like(X)
        for _ in range(2):
            F.sweep_g(X32, B, pl.C.astype(np.float32), pl.D, first)
        assert np.array_equal(X32, X)



@pytest.mark.parametrize("first", [0, 1])
def test_a_sweep_from_zero_ignores_what_the_iterate_held(stencil, first):
    """The V-cycles' first sweep starts from a zero iterate without zeroing it first: the fine
    and the coarse packed kernels equal the plain sweep of a zeroed iterate (exactly)."""
    u, cx, cy, dg, _ = stencil
    rng = np.random.default_rng(5)
    fine = F.PackedFine.build(u, cx, cy, dg)
    B = fine.to_packed(np.where(u, rng.standard_normal(u.shape), 0.0), np.float32)
    garbage = fine.to_packed(rng.standard_normal(u.shape) + 3.0, np.float32)  # halo stays 0
    ref = fine.zeros(np.float32)
    F.sweep(ref, B, fine.code, fine.D, first)
    F.sweep_from_zero(garbage, B, fine.code, fine.D, first)
    assert np.array_equal(garbage, ref) and np.abs(ref).max() > 0
    lv = G.Level(u, cx, cy, dg).coarsen()
    pl = F.PackedLevel(lv)
    Bc = F.PackedFine(lv.shape).to_packed(np.where(lv.m, rng.standard_normal(lv.shape), 0.0), np.float32)
    ref_c = np.zeros(pl.pshape, np.float32)
    X = F.PackedFine(lv.shape).to_packed(rng.standard_normal(lv.shape) - 2.0, np.float32)
    F.sweep_g(ref_c, Bc, pl.C, pl.D, first)
    F.sweep_g_from_zero(X, Bc, pl.C, pl.D, first)
    assert np.array_equal(X, ref_c) and np.abs(ref_c).max() > 0


@pytest.mark.parametrize("scale", [1.0, 0.7])
def test_packed_to_packed_transfers_equal_the_natural_ones(stencil, scale):
    """Restriction into the next packed level's right-hand side and prolongation from its packed
    correction do the natural-layout transfers' arithmetic exactly (odd sides: partial blocks)."""
    from hpfviz.field import gmg_transfer as T

    u, cx, cy, dg, _ = stencil
    rng = np.random.default_rng(6)
    fine = F.PackedFine.build(u, cx, cy, dg)
    lv1 = G.Level(u, scale * cx, scale * cy, dg).coarsen()
    lv2 = lv1.coarsen()
    pack1 = F.PackedFine(lv1.shape).to_packed
    pack2 = F.PackedFine(lv2.shape).to_packed
    # fine -> level 1
    B = fine.to_packed(np.where(u, rng.standard_normal(u.shape), 0.0), np.float32)
    X = fine.to_packed(np.where(u, rng.standard_normal(u.shape), 0.0), np.float32)
    rc = np.zeros(lv1.shape)
    F.residual_restrict(X, B, fine.code, rc)
    Bc = np.zeros((2, lv1.shape[0] + 2, (lv1.shape[1] + 1) // 2 + 2), np.float32)
    T.residual_restrict_packed(X, B, fine.code, Bc)
    assert np.array_equal(Bc, pack1(rc, np.float32)) and np.abs(rc).max() > 0
    e = rng.standard_normal(lv1.shape).astype(np.float32)
    ep = np.zeros((lv1.shape[0] + 2, lv1.shape[1] + 2))
    ep[1:-1, 1:-1] = e
    X2 = X.copy()
    F.prolong_add(X, ep, fine.D, 2.0)
    T.prolong_add_packed(X2, pack1(e, np.float32), fine.D, 2.0)
    assert np.array_equal(X, X2)
    # level 1 -> level 2 (byte or float32 conductances)
    pl = F.PackedLevel(lv1)
    B1 = pack1(np.where(lv1.m, rng.standard_normal(lv1.shape), 0.0), np.float32)
    X1 = pack1(np.where(lv1.m, rng.standard_normal(lv1.shape), 0.0), np.float32)
    rc2 = np.zeros(lv2.shape)
    F.residual_restrict_g(X1, B1, pl.C, pl.G, rc2)
    Bc2 = np.zeros((2, lv2.shape[0] + 2, (lv2.shape[1] + 1) // 2 + 2), np.float32)
    T.residual_restrict_g_packed(X1, B1, pl.C, pl.G, Bc2)
    assert np.array_equal(Bc2, pack2(rc2, np.float32)) and np.abs(rc2).max() > 0
