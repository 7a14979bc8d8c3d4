"""The coarse side of the multigrid in a sensed run's re-solves (on demand, not collected by pytest):

    python tests/bench/bench_coarse.py [--n 256] [--duration 120] [--every 4] [--reps 200]

A kinematic robot with a 3 m, 180-ray lidar drives the paper room at n x n (as
``bench_sensing.py``); its belief masks are replayed, interleaved in this one process, through
two configurations of everything below the fine level:

* ``before``: the last grid level in the natural layout (stride-2 sweeps, one compiled call per
  kernel), its first graph level built by scipy.sparse (the level's matrix, ``aggregate``,
  ``P^T A P``), the LDL^T factor's lower part taken by ``sp.tril``;
* ``after`` (the default): the last grid level packed (:mod:`hpfviz.field.gmg_last`), the first
  graph level built in compiled passes (:mod:`hpfviz.field.gmg_coarse`), the factor's lower
  part in one compiled pass, and a rebuild's factor in the previous build's elimination order
  by the compiled LDL^T of :mod:`hpfviz.field.gmg_ldl` instead of SuperLU.

All but the last give the same solves to the bit (tests/field/test_gmg_graph.py); the last
rounds the factor differently (the same exact coarse solve to round-off).  The bench reports
whether every re-solve took the same CG iterations.

1. **Re-solves** (``Replanner.resolve``, warm start + reused coarse solve), as in a run (the
   flatness remedy deferred): wall and CPU medians, CG iterations, coarse rebuilds, ratios.
2. **Coarse setup** (``GMG._coarse_setup``: what a rebuild costs) on every ``--every``-th mask,
   the previous such mask's graph levels as its hint.
3. **PCG alone** on the same masks (fresh hierarchy, cold start, tol 1e-10).
4. **Per cycle**: the coarse side as the fine level calls it (below its restriction) and a whole
   preconditioner application (the fine V-cycle and all below), medians of ``--reps`` calls.

BLAS is held to one thread, as in the engine's solves.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_sensing import machine, room  # noqa: E402

CONFIGS = ("before", "after")


def _ldl_factor_tril(A: Any) -> Any:
    """The factor with its lower part taken by scipy (``before``)."""
    import scipy.sparse as sp

    from hpfviz.field.solvers import spd_lu

    lu = spd_lu(sp.csc_matrix(A))
    L = sp.csc_matrix(sp.tril(lu.L, k=-1))
    L.sort_indices()
    return (lu.perm_r.astype(np.int64), L.indptr.astype(np.int64), L.indices.astype(np.int64),
            np.ascontiguousarray(L.data), np.ascontiguousarray(1.0 / lu.U.diagonal()))


@contextmanager
def config(name: str) -> Iterator[None]:
    """The coarse side of configuration ``name`` for hierarchies built inside."""
    from hpfviz.field import gmg as G
    from hpfviz.field import gmg_graph as GG
    from hpfviz.field import gmg_last as GL

    saved = G.first_graph_level, GL.PackedLast.build, GG.ldl_factor, GG.GraphHierarchy._factor_by_hint
    if name == "before":
        G.first_graph_level = lambda *a: None  # type: ignore[assignment]
        GL.PackedLast.build = classmethod(lambda cls, *a, **k: None)  # type: ignore[method-assign,assignment]
        GG.ldl_factor = _ldl_factor_tril
        GG.GraphHierarchy._factor_by_hint = lambda self, keys, hint: None  # type: ignore[method-assign]
    try:
        yield
    finally:
        (G.first_graph_level, GL.PackedLast.build, GG.ldl_factor,  # type: ignore[method-assign]
         GG.GraphHierarchy._factor_by_hint) = saved


def timed(fn: Callable[[], Any]) -> tuple[Any, float, float]:
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, 1e3 * (time.perf_counter() - w), 1e3 * (time.process_time() - c)


def report(title: str, rows: dict[str, list[tuple[float, float]]], extra: dict[str, str] | None = None) -> None:
    print(title)
    if not rows["before"]:  # e.g. a grid too small for graph levels
        print("  (nothing measured)")
        return
    base = np.median(np.asarray(rows["before"]), axis=0)
    for name, v in rows.items():
        wall, cpu = np.median(np.asarray(v), axis=0)
        print(f"  {name:7} wall {wall:8.4f}  cpu {cpu:8.4f}   ratio to before: wall {wall / base[0]:.2f}, "
              f"cpu {cpu / base[1]:.2f}" + (f"   {extra[name]}" if extra else ""))


def reps(fn: Callable[[], Any], n: int) -> tuple[float, float]:
    """Median wall and CPU [ms] of one call, over batches of 10."""
    ts = []
    for _ in range(max(1, n // 10)):
        _, w, c = timed(lambda: [fn() for _ in range(10)])
        ts.append((w / 10, c / 10))
    out = np.median(np.asarray(ts), axis=0)
    return float(out[0]), float(out[1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--every", type=int, default=4, help="setup, PCG and per-cycle parts on every k-th mask")
    ap.add_argument("--reps", type=int, default=200)
    args = ap.parse_args(argv)

    from hpfviz.field import gmg as G
    from hpfviz.field import gmg_fine as F
    from hpfviz.field import gmg_transfer as T
    from hpfviz.field.engine import solve, warm_up
    from hpfviz.field.problem import build_problem
    from hpfviz.field.replan import Replanner, plan_mask
    from hpfviz.field.solvers import one_blas_thread
    from hpfviz.sensing import OCCUPIED, replay
    from hpfviz.sim import simulate

    print("machine:", machine())
    warm_up()
    sc = room(args.n)
    r = simulate(sc, "kinematic", {"scaling": "unit", "a": 0.5}, duration=args.duration)
    grid, radius, goal, start = sc.grid(), sc.terminal_radius(), tuple(sc.goal), tuple(sc.start)
    seq = []
    for t in r.history.replan_times:
        p = r.positions[int(np.searchsorted(r.t, t))]
        seq.append((replay(r.history.belief_shape, r.history.diffs, until=t) == OCCUPIED, (float(p[0]), float(p[1]))))
    first_mask = replay(r.history.belief_shape, r.history.diffs, until=0.0) == OCCUPIED
    print(f"{len(seq)} belief masks of a {r.metrics['duration_s']:.1f} s run at {args.n}^2 ({r.status})")

    # 1. the run's re-solves, the configurations interleaved mask by mask (the remedy deferred)
    planners = {}
    for name in CONFIGS:
        with config(name):
            first = solve(plan_mask(first_mask, grid, start, goal, radius), grid, start, goal, terminal_radius=radius)
            planners[name] = Replanner(first, mask=first_mask)
    rows: dict[str, list[tuple[float, float]]] = {name: [] for name in CONFIGS}
    its: dict[str, list[int]] = {name: [] for name in CONFIGS}
    for mask, p in seq:
        for name in CONFIGS:
            with config(name):
                out, w, c = timed(lambda rp=planners[name], m=mask, q=p: rp.resolve(m, q, defer_remedy=True))
            rows[name].append((w, c))
            if out.field is not None:
                its[name].append(out.field.info.iterations)
    print("  CG iterations identical in every re-solve:", its["before"] == its["after"],
          f"(total before {sum(its['before'])}, after {sum(its['after'])})")
    means = {k: np.mean(np.asarray(v), axis=0) for k, v in rows.items()}
    report("re-solves (Replanner.resolve, as in a run, remedy deferred) median [ms]:", rows,
           {k: f"mean wall {means[k][0]:.3f} cpu {means[k][1]:.3f} (with the rebuilds); CG iterations mean "
               f"{np.mean(v):.2f}; coarse solve built {planners[k].hierarchy.built}x, "
               f"reused {planners[k].hierarchy.reused}x" for k, v in its.items()})

    # 2.-4.: on fresh hierarchies of every k-th mask
    setup_rows: dict[str, list[tuple[float, float]]] = {name: [] for name in CONFIGS}
    pcg_rows: dict[str, list[tuple[float, float]]] = {name: [] for name in CONFIGS}
    pcg_its: dict[str, list[int]] = {name: [] for name in CONFIGS}
    coarse_rows: dict[str, list[tuple[float, float]]] = {name: [] for name in CONFIGS}
    vc_rows: dict[str, list[tuple[float, float]]] = {name: [] for name in CONFIGS}
    sizes: dict[str, list[int]] = {}
    rng = np.random.default_rng(0)
    prev_graph: dict[str, Any] = {}
    with one_blas_thread():
        for mask, p in seq[:: args.every]:
            try:
                prob, _, _ = build_problem(plan_mask(mask, grid, p, goal, radius), grid, p, goal,
                                           terminal_radius=radius)
            except Exception:  # the robot's cells overlap the goal's: the re-planner's other path
                continue
            u, cx, cy, dg, rhs = prob.stencil()
            B32 = None
            for name in CONFIGS:
                with config(name):
                    gm = G.GMG(G.Level(u, cx, cy, dg))
                    fine = gm.fine
                    if gm.graph is None or fine is None or len(gm.levels) != 2:
                        continue
                    sizes[name] = gm.sizes
                    # a rebuild as a re-planner does it: the graph levels of an earlier mask as the hint
                    hint = prev_graph.get(name)
                    prev_graph[name] = gm.graph
                    if hint is not None:
                        setup_rows[name].append(reps(lambda gm=gm, h=hint: gm._coarse_setup(G.MAX_COARSE_LU, h), 20))
                    (_, it, res), w, c = timed(lambda gm=gm, rhs=rhs: G.pcg(gm, rhs, None, 1e-10))
                    assert res <= 1e-10
                    pcg_rows[name].append((w, c))
                    pcg_its[name].append(it)
                    if B32 is None:
                        B32 = fine.to_packed(np.where(u, rng.standard_normal(u.shape), 0.0), np.float32)
                    Z = fine.zeros(np.float32)
                    F.sweep(Z, B32, fine.code, fine.D, 0)
                    last = gm.last
                    Zw = Z.copy()  # each call from the same iterate (the copy is timed in both)
                    if last is not None:  # restriction + the packed last level + prolongation
                        def coarse(gm=gm, fine=fine, Z=Z, Zw=Zw, last=last, B32=B32) -> None:
                            assert gm.graph is not None
                            Zw[...] = Z
                            T.residual_restrict_packed(Zw, B32, fine.code, last.B)
                            T.prolong_add_packed(Zw, last.cycle(gm.graph, gm.alpha, gm.nu), fine.D, gm.alpha)
                    else:  # restriction + the natural last level + prolongation
                        def coarse(gm=gm, fine=fine, Z=Z, Zw=Zw, last=last, B32=B32) -> None:
                            Zw[...] = Z
                            rc = gm._buffer(("rc", 0), gm.levels[1].shape)
                            F.residual_restrict(Zw, B32, fine.code, rc)
                            F.prolong_add(Zw, gm.vcycle(rc, 1), fine.D, gm.alpha)
                    coarse_rows[name].append(reps(coarse, args.reps))
                    vc_rows[name].append(reps(lambda gm=gm, fine=fine, B=B32: fine.vcycle(gm, B), args.reps))
    for name in CONFIGS:
        print(f"  {name:7} levels (unknowns): {sizes.get(name)}")
    report(f"coarse setup (a rebuild: GMG._coarse_setup), {len(setup_rows['before'])} masks, median [ms]:",
           setup_rows)
    report(f"PCG alone, {len(pcg_rows['before'])} fresh hierarchies, median [ms]:", pcg_rows,
           {k: f"iterations mean {np.mean(v):.2f}" for k, v in pcg_its.items()})
    report("the coarse side (restriction, last level and below, prolongation) per cycle, median [ms]:",
           coarse_rows)
    report("one preconditioner application (fine V-cycle and all below) median [ms]:", vc_rows)
    print("target (tests/bench/bench_sensing.py): re-solve median <= 15 ms at 256^2")
    return 0


if __name__ == "__main__":
    sys.exit(main())
