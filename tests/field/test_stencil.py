"""Problem.stencil (the grid form the multigrid reads, one compiled pass) and Problem.system
(the sparse matrix the direct solver and AMG read, built from the stencil) against the finite
volume equations written out cell by cell."""

import numpy as np
import pytest

from hpfviz.field import Grid, build_problem
from hpfviz.field.problem import Problem, interior_faces


def apply_stencil(st, v):
    u, cx, cy, dg, _ = st
    diag = dg + cx[:, 1:] + cx[:, :-1] + cy[1:, :] + cy[:-1, :]
    p = np.zeros((v.shape[0] + 2, v.shape[1] + 2))
    p[1:-1, 1:-1] = np.where(u, v, 0.0)
    out = (diag * p[1:-1, 1:-1] - cx[:, :-1] * p[1:-1, :-2] - cx[:, 1:] * p[1:-1, 2:]
           - cy[:-1, :] * p[:-2, 1:-1] - cy[1:, :] * p[2:, 1:-1])
    return np.where(u, out, 0.0)


def reference(prob, v):
    """``(A v, b)`` over the unknowns from the face-by-face definition (problem.py's docstring):
    a face to an unknown contributes c (v_i - v_j), to a fixed cell c v_i (and c V_fixed to b),
    to a blocked cell or the outside wall_c v_i (and wall_c wall_value to b)."""
    ny, nx = prob.domain.shape
    u = prob.domain & ~prob.fixed
    Av, b = [], []
    for j in range(ny):
        for i in range(nx):
            if not u[j, i]:
                continue
            acc, rhs = 0.0, 0.0
            for jn, i_n, c in ((j, i - 1, prob.cx[j, i]), (j, i + 1, prob.cx[j, i + 1]),
                               (j - 1, i, prob.cy[j, i]), (j + 1, i, prob.cy[j + 1, i])):
                if not (0 <= jn < ny and 0 <= i_n < nx) or not prob.domain[jn, i_n]:
                    acc += prob.wall_c * v[j, i]
                    rhs += prob.wall_c * prob.wall_value
                elif prob.fixed[jn, i_n]:
                    acc += c * v[j, i]
                    rhs += c * prob.values[jn, i_n]
                else:
                    acc += c * (v[j, i] - v[jn, i_n])
            Av.append(acc)
            b.append(rhs)
    return np.array(Av), np.array(b)


@pytest.mark.parametrize("bc", ["neumann", "dirichlet"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stencil_is_the_matrix(bc, seed):
    from hpfviz.errors import UserError

    rng = np.random.default_rng(seed)
    while True:  # a random layout whose start reaches the goal
        ny, nx = rng.integers(5, 30, 2)
        b = rng.random((ny, nx)) < 0.25
        b[0, 0] = b[-1, -1] = False
        g = Grid(nx=int(nx), ny=int(ny), resolution=0.5)
        try:
            prob, _, _ = build_problem(b, g, (0.25, 0.25), ((nx - 0.5) * 0.5, (ny - 0.5) * 0.5), bc=bc,
                                       terminal_radius=0.6)
            break
        except UserError:
            continue
    # NAHPF-like non-unit conductances too
    fx, fy = interior_faces(prob.domain)
    prob = Problem(grid=g, domain=prob.domain, fixed=prob.fixed, values=prob.values,
                   cx=fx * rng.uniform(0.2, 2.0, fx.shape), cy=fy * rng.uniform(0.2, 2.0, fy.shape),
                   wall_c=prob.wall_c)
    st = prob.stencil()
    A, rhs, idx = prob.system()
    assert np.array_equal(st[0], idx >= 0)
    v = rng.standard_normal((ny, nx))
    assert np.allclose(apply_stencil(st, v)[idx >= 0], A @ v[idx >= 0], rtol=0, atol=1e-12)
    assert np.allclose(st[4][idx >= 0], rhs, rtol=0, atol=1e-12)
    ref_Av, ref_b = reference(prob, v)
    assert np.allclose(A @ v[idx >= 0], ref_Av, rtol=0, atol=1e-12)
    assert np.allclose(rhs, ref_b, rtol=0, atol=1e-12)
    assert not st[4][idx < 0].any() and not st[3][idx < 0].any()
    # conductances only between two unknowns
    u = st[0]
    assert not st[1][:, 1:-1][~(u[:, 1:] & u[:, :-1])].any() and not st[1][:, [0, -1]].any()


def stencil_by_definition(prob):
    """:meth:`Problem.stencil` in plain Python: every entry, the sums of ``dg``/``rhs`` in the order
    west, east, south, north (the same roundings as the compiled pass)."""
    ny, nx = prob.domain.shape
    u = prob.domain & ~prob.fixed
    cxu, cyu, dg, rhs = np.zeros((ny, nx + 1)), np.zeros((ny + 1, nx)), np.zeros((ny, nx)), np.zeros((ny, nx))
    for j in range(ny):
        for i in range(nx):
            if i > 0 and u[j, i] and u[j, i - 1]:
                cxu[j, i] = prob.cx[j, i]
            if j > 0 and u[j, i] and u[j - 1, i]:
                cyu[j, i] = prob.cy[j, i]
            if not u[j, i]:
                continue
            d = r = 0.0
            for jn, i_n, c in ((j, i - 1, prob.cx[j, i]), (j, i + 1, prob.cx[j, i + 1]),
                               (j - 1, i, prob.cy[j, i]), (j + 1, i, prob.cy[j + 1, i])):
                if not (0 <= jn < ny and 0 <= i_n < nx) or not prob.domain[jn, i_n]:
                    d += prob.wall_c
                    r += prob.wall_c * prob.wall_value
                elif prob.fixed[jn, i_n]:
                    d += c
                    r += c * prob.values[jn, i_n]
            dg[j, i], rhs[j, i] = d, r
    return u, cxu, cyu, dg, rhs


@pytest.mark.parametrize("bc", ["neumann", "dirichlet"])
@pytest.mark.parametrize("seed", range(12))
def test_the_compiled_stencil_equals_its_definition_bit_for_bit(bc, seed):
    rng = np.random.default_rng(100 + seed)
    ny, nx = (int(k) for k in rng.integers(1, 25, 2))
    domain = rng.random((ny, nx)) < 0.8
    fixed = domain & (rng.random((ny, nx)) < 0.15)
    values = np.where(fixed, rng.random((ny, nx)), 0.0)
    fx, fy = interior_faces(domain)
    prob = Problem(grid=None, domain=domain, fixed=fixed, values=values, cx=fx * rng.uniform(0.2, 2.0, fx.shape),
                   cy=fy * rng.uniform(0.2, 2.0, fy.shape), wall_c=1.0 if bc == "dirichlet" else 0.0,
                   wall_value=float(rng.uniform(0.5, 1.5)))
    for _ in range(2):  # the second call gets freed memory full of NaN for its outputs (when reused)
        got = prob.stencil()
        for g, w in zip(got, stencil_by_definition(prob), strict=True):
            assert g.dtype == w.dtype and g.shape == w.shape
            np.testing.assert_array_equal(np.ascontiguousarray(g).view(np.uint8),
                                          np.ascontiguousarray(w).view(np.uint8))
        shapes = [a.shape for a in got]
        del got, g
        garbage = [np.full(s, np.nan) for s in shapes]
        del garbage
