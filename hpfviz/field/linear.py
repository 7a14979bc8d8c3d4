"""One solve dispatch for a :class:`~hpfviz.field.problem.Problem`: ``(V (ny, nx), SolveInfo)``.

* ``gmg`` (the default of :func:`hpfviz.field.solve`): geometric multigrid on the stencil,
  :mod:`hpfviz.field.gmg`;
* ``amg``, ``direct``, ``sor``: the assembled matrix through :func:`hpfviz.field.solvers.solve_linear`;
* ``direct`` with a previous field, and ``direct_reuse``: the terminal-independent factorisation
  of :class:`~hpfviz.field.solvers.TerminalSolver`, reused when only the terminals moved.

The field engine, the NAHPF Picard loop and the flatness remedy's nested solves all come
through here.
"""

from __future__ import annotations

import time
from typing import Any, Protocol

import numpy as np

from ._jit import jit
from ._types import BoolArray, FloatArray, IntArray, Progress
from .gmg import HierarchyCache, solve_gmg_problem
from .problem import Problem
from .solvers import SolveInfo, TerminalSolver, rel_residual, solve_linear


class WarmStart(Protocol):
    """What a solve reads of a previous field (:class:`hpfviz.field.Field`): its potential, and
    the terminal solver it keeps."""

    @property
    def potential(self) -> FloatArray: ...
    @property
    def _cache(self) -> dict[str, Any]: ...


@jit
def _unknown_values(V: FloatArray, domain: BoolArray, fixed: BoolArray, out: FloatArray) -> bool:
    """``out`` = ``V`` on the unknown cells (``domain`` off ``fixed``) where it is finite, 0 elsewhere;
    whether some unknown cell's ``V`` is not finite."""
    missing = False
    for j in range(V.shape[0]):
        for i in range(V.shape[1]):
            v = V[j, i]
            if domain[j, i] and not fixed[j, i]:
                if np.isfinite(v):
                    out[j, i] = v
                else:
                    out[j, i] = 0.0
                    missing = True
            else:
                out[j, i] = 0.0
    return missing


def _warm_guess(V: FloatArray, prob: Problem, fill: float | None) -> FloatArray:
    """The multigrid's initial guess on the grid from a previous potential ``V``: ``V`` on the
    unknown cells, where it is not finite ``fill`` (default the mean of its finite values), 0 off
    the unknowns (which the multigrid does not read)."""
    xg = np.empty(V.shape)
    if _unknown_values(np.ascontiguousarray(V, dtype=float), np.ascontiguousarray(prob.domain),
                       np.ascontiguousarray(prob.fixed), xg):
        f = float(np.nanmean(V)) if fill is None else fill
        xg = np.where(prob.unknown & ~np.isfinite(V), f, xg)
    return xg


def _initial_guess(prob: Problem, idx: IntArray, warm: WarmStart | None, bc: str) -> FloatArray | None:
    if warm is None or warm.potential.shape != prob.domain.shape:
        return None
    v = warm.potential[idx >= 0]
    ok = np.isfinite(v)
    if not ok.any():
        return None
    fill = 1.0 if bc == "dirichlet" else float(np.mean(v[ok]))
    return np.where(ok, v, fill)


def solve_problem(
    prob: Problem, *, method: str = "amg", tol: float = 1e-10, warm: WarmStart | None = None,
    progress: Progress | None = None, x0: FloatArray | None = None, hierarchy: HierarchyCache | None = None,
) -> tuple[FloatArray, SolveInfo]:
    """Solve one :class:`Problem`; returns ``(V (ny, nx), SolveInfo)``.  ``warm`` a previous
    :class:`~hpfviz.field.Field` of the same grid (initial guess, or its factorisation for
    ``direct``), ``x0`` an initial guess over the unknowns (the system's order), ``hierarchy``
    (gmg) the multigrid kept across solves (:class:`~hpfviz.field.gmg.HierarchyCache`)."""
    t0 = time.perf_counter()
    if method == "direct" and warm is not None or method == "direct_reuse":
        return solve_terminal(prob, warm, t0)
    if method == "gmg":
        xg = None
        if x0 is not None:
            xg = np.zeros(prob.domain.shape)
            xg[prob.index() >= 0] = x0
        elif warm is not None and warm.potential.shape == prob.domain.shape:
            xg = _warm_guess(warm.potential, prob, 1.0 if prob.wall_c else None)
        V, extra = solve_gmg_problem(prob, xg, tol=tol, progress=progress, cache=hierarchy)
        return V, SolveInfo(
            method="gmg", iterations=extra["iterations"], residual=extra["residual"],
            solve_s=time.perf_counter() - t0, warm_started=xg is not None, setup_s=extra["setup_s"],
            unknowns=int(np.count_nonzero(prob.unknown)), reused_factor=bool(extra.get("reused", False)),
        )
    A, b, idx = prob.system()
    if x0 is None:
        x0 = _initial_guess(prob, idx, warm, "dirichlet" if prob.wall_c else "neumann")
    if A.shape[0] == 0:
        return prob.assemble(np.zeros(0)), SolveInfo(method, 0, 0.0, time.perf_counter() - t0)
    x, extra = solve_linear(method, A, b, x0, tol=tol, idx=idx, progress=progress)
    info = SolveInfo(
        method=method, iterations=int(extra.get("iterations", 0)), residual=rel_residual(A, b, x),
        solve_s=time.perf_counter() - t0, warm_started=x0 is not None, setup_s=float(extra.get("setup_s", 0.0)),
        unknowns=int(A.shape[0]),
    )
    return prob.assemble(x), info


def solve_terminal(prob: Problem, warm: WarmStart | None, t0: float | None = None) -> tuple[FloatArray, SolveInfo]:
    """Direct solve through a :class:`TerminalSolver`, reused from ``warm`` (a previous field)
    when it fits; the solver travels on as ``SolveInfo.terminal_solver``."""
    t0 = time.perf_counter() if t0 is None else t0
    ts = None
    if warm is not None:
        ts = warm._cache.get("terminal_solver")
        if ts is not None and not ts.matches(prob.domain, prob.cx, prob.cy, prob.wall_c):
            ts = None
    reused = ts is not None
    if ts is None:
        ts = TerminalSolver(prob.domain, prob.cx, prob.cy, prob.wall_c, prob.wall_value).remember(prob.cx, prob.cy)
    full = ts.solve(prob.fixed, prob.values)
    V = np.full(prob.domain.shape, np.nan)
    V[prob.domain] = full  # ts.idx numbers the domain in the same row-major order
    V[prob.fixed & prob.domain] = prob.values[prob.fixed & prob.domain]
    A, b, idx = prob.system()
    x = V[idx >= 0]
    info = SolveInfo(
        method="direct", iterations=1, residual=rel_residual(A, b, x) if A.shape[0] else 0.0,
        solve_s=time.perf_counter() - t0, warm_started=reused, setup_s=0.0 if reused else ts.setup_s,
        unknowns=int(A.shape[0]), reused_factor=reused, terminal_solver=ts,
    )
    return V, info
