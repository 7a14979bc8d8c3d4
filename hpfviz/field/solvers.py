"""Linear solvers for the HPF system ``A v = b`` (:mod:`hpfviz.field.problem`).

* ``amg``    pyamg smoothed aggregation + CG; BLAS pinned to one thread around the setup
             (NOTES §1b: OpenBLAS threading made the setup 10-30x slower on 2 cores).
* ``direct`` sparse LU (SuperLU).  Factorisation reuse for moving terminals lives in
             :class:`TerminalSolver` (grounded Laplacian / capacitance trick, NOTES §1b).
* ``sor``    vectorised red-black SOR with Young's optimal omega — the teaching baseline.
* ``gmg``    geometric multigrid for masked grids (:mod:`hpfviz.field.gmg`).

Every iterative method stops on the relative residual ``|b - A v| / |b| <= tol``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

METHODS = ("amg", "direct", "sor", "gmg")


@dataclass
class SolveInfo:
    """How a field was solved: ``method``, ``iterations`` (cycles / sweeps; 1 for direct),
    ``residual`` (final relative residual |b - A v| / |b|), ``solve_s`` [s] wall time of
    setup + solve, ``warm_started``, ``setup_s`` [s] part spent on setup/factorisation,
    ``unknowns`` (size of the linear system), ``reused_factor`` (direct: no refactorisation),
    ``nahpf_iterations`` (fixed-point iterations of the anisotropic conductivity, 0 if none)."""

    method: str
    iterations: int
    residual: float
    solve_s: float
    warm_started: bool = False
    setup_s: float = 0.0
    unknowns: int = 0
    reused_factor: bool = False
    nahpf_iterations: int = 0


def rel_residual(A, b, x) -> float:
    nb = float(np.linalg.norm(b))
    r = float(np.linalg.norm(b - A @ x))
    return r / nb if nb > 0 else r


def _progress(progress, k: int, res: float) -> None:
    if progress is not None:
        progress(k, res)


def solve_direct(A, b, x0=None, tol=1e-10, progress=None):
    t0 = time.perf_counter()
    lu = spla.splu(sp.csc_matrix(A), permc_spec="COLAMD")
    setup = time.perf_counter() - t0
    x = lu.solve(b)
    return x, dict(iterations=1, setup_s=setup, factor=lu)


def solve_amg(A, b, x0=None, tol=1e-10, progress=None, maxiter=500):
    import pyamg
    from threadpoolctl import threadpool_limits

    t0 = time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        ml = pyamg.smoothed_aggregation_solver(A, symmetry="hermitian", max_coarse=500)
    setup = time.perf_counter() - t0
    res: list[float] = []
    nb = float(np.linalg.norm(b)) or 1.0

    def cb(xk):
        _progress(progress, len(res), float(res[-1]) / nb if res else float("nan"))

    x = ml.solve(b, x0=x0, tol=tol, maxiter=maxiter, accel="cg", residuals=res, callback=cb if progress else None)
    # pyamg's CG measures against its initial residual; make sure of |b - Ax| / |b| <= tol
    it = max(len(res) - 1, 0)
    for _ in range(5):
        if rel_residual(A, b, x) <= tol:
            break
        r2: list[float] = []
        x = ml.solve(b, x0=x, tol=tol * 0.1, maxiter=maxiter, accel="cg", residuals=r2)
        it += max(len(r2) - 1, 0)
    return x, dict(iterations=it, setup_s=setup)


def red_black_split(idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unknown numbers of the red (iy+ix even) and black cells of an index grid."""
    iy, ix = np.nonzero(idx >= 0)
    col = (iy + ix) % 2
    k = idx[iy, ix]
    return k[col == 0], k[col == 1]


def jacobi_radius(A, D) -> float:
    """Spectral radius of the Jacobi iteration ``I - D^-1 A`` (Lanczos on the symmetric
    scaling ``I - D^-1/2 A D^-1/2``; the graph is bipartite so the spectrum is symmetric)."""
    n = A.shape[0]
    if n < 3:
        return 0.0
    s = 1.0 / np.sqrt(D)
    S = sp.diags(s) @ A @ sp.diags(s)
    if n < 400:
        lam = np.linalg.eigvalsh(S.toarray())
        return float(max(abs(1 - lam.min()), abs(1 - lam.max())))
    try:
        lam = spla.eigsh(S, k=1, which="SA", tol=1e-8, maxiter=20000, ncv=min(n - 1, 40))[0][0]
    except spla.ArpackNoConvergence as exc:
        lam = float(np.min(exc.eigenvalues)) if len(exc.eigenvalues) else 1e-6
    return float(min(max(1.0 - lam, 0.0), 1.0 - 1e-14))


def young_omega(rho_j: float) -> float:
    """Young's optimal SOR parameter ``2 / (1 + sqrt(1 - rho_J^2))``."""
    return 2.0 / (1.0 + np.sqrt(max(1.0 - rho_j * rho_j, 0.0)))


def solve_sor(A, b, x0=None, tol=1e-10, progress=None, *, idx=None, omega=None, maxiter=2_000_000,
              check_every=20):
    """Red-black SOR.  ``idx (ny, nx)`` gives the cell colouring; one iteration = one full
    sweep (red then black half-sweeps, each a sparse mat-vec of the off-colour coupling)."""
    t0 = time.perf_counter()
    A = sp.csr_matrix(A)
    D = A.diagonal()
    red, black = red_black_split(idx)
    Arb = A[red][:, black]
    Abr = A[black][:, red]
    if omega is None:
        omega = young_omega(jacobi_radius(A, D))
    setup = time.perf_counter() - t0
    x = np.zeros_like(b) if x0 is None else np.array(x0, dtype=float)
    xr, xb = x[red], x[black]
    br, bb = b[red], b[black]
    Dr, Db = D[red], D[black]
    nb = float(np.linalg.norm(b)) or 1.0
    it = 0
    res = np.inf
    while it < maxiter:
        xr += omega * ((br - Arb @ xb) / Dr - xr)
        xb += omega * ((bb - Abr @ xr) / Db - xb)
        it += 1
        if it % check_every == 0 or it == maxiter:
            rr = br - Arb @ xb - Dr * xr  # red residual after the black update
            rb = bb - Abr @ xr - Db * xb  # black residual is zero after its own half-step... not with omega
            res = float(np.sqrt(rr @ rr + rb @ rb)) / nb
            _progress(progress, it, res)
            if res <= tol:
                break
    x[red], x[black] = xr, xb
    return x, dict(iterations=it, setup_s=setup, omega=float(omega))


def solve_linear(method: str, A, b, x0=None, *, tol=1e-10, idx=None, progress=None, **kw):
    """Dispatch to a solver; returns ``(x, extra dict)`` with iterations and setup time."""
    if method == "direct":
        return solve_direct(A, b, x0, tol, progress)
    if method == "amg":
        return solve_amg(A, b, x0, tol, progress)
    if method == "sor":
        return solve_sor(A, b, x0, tol, progress, idx=idx, **kw)
    if method == "gmg":
        from .gmg import solve_gmg

        return solve_gmg(A, b, x0, tol, progress, idx=idx)
    from ..errors import UserError

    raise UserError(f"unknown solver {method!r}; choose one of {', '.join(METHODS)}")
