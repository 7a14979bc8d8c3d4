"""The coarse solve of a sensed run's re-solves (on demand, not collected by pytest):

    python tests/bench/bench_coarse.py [--n 256] [--duration 120] [--every 4] [--reps 200]

A kinematic robot with a 3 m, 180-ray lidar drives the paper room at n x n (as
``bench_sensing.py``); its belief masks are replayed, interleaved in this one process, through
three configurations of the solve below the grid levels (:mod:`hpfviz.field.gmg_graph`):

* ``before``: graph levels down to ``DENSE_MAX`` unknowns (a dense inverse), the W-cycle run
  level by level from Python (``GraphHierarchy.cycle_reference``);
* ``compiled W``: the same levels and numerics, the W-cycle one compiled call;
* ``after`` (the default): graph levels down to ``EXACT_MAX`` unknowns solved by a sparse
  LDL^T factor (at 256^2: the first aggregated level itself), one compiled call.

1. **Re-solves** (``Replanner.resolve``, warm start + reused coarse solve), as in a run (the
   flatness remedy deferred) and with the remedy: wall and CPU medians, CG iterations, ratios
   to ``before``.
2. **PCG alone** on every ``--every``-th mask (fresh hierarchy, cold start, tol 1e-10).
3. **Per cycle**: the coarse solve alone (one ``graph.cycle``) and a whole preconditioner
   application (the fine V-cycle with everything below it), medians of ``--reps`` calls.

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

CONFIGS = ("before", "compiled W", "after")


@contextmanager
def config(name: str) -> Iterator[None]:
    """The coarse solve of configuration ``name`` for hierarchies built and cycles run inside."""
    from hpfviz.field import gmg_graph as GG

    exact, cycle = GG.EXACT_MAX, GG.GraphHierarchy.cycle
    if name in ("before", "compiled W"):
        GG.EXACT_MAX = GG.DENSE_MAX
    if name == "before":
        GG.GraphHierarchy.cycle = GG.GraphHierarchy.cycle_reference  # type: ignore[method-assign]
    try:
        yield
    finally:
        GG.EXACT_MAX, GG.GraphHierarchy.cycle = exact, cycle  # type: ignore[method-assign]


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
        print(f"  {name:11} wall {wall:8.3f}  cpu {cpu:8.3f}   ratio to before: wall {wall / base[0]:.2f}, "
              f"cpu {cpu / base[1]:.2f}" + (f"   {extra[name]}" if extra else ""))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--every", type=int, default=4, help="PCG and per-cycle parts on every k-th mask")
    ap.add_argument("--reps", type=int, default=200)
    args = ap.parse_args(argv)


    from hpfviz.field import gmg as G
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

    # 1. the run's re-solves, the three configurations interleaved mask by mask; as in a run (the
    # flatness remedy deferred) and in full
    for defer, title in ((True, "as in a run, remedy deferred"), (False, "remedy included")):
        planners = {}
        for name in CONFIGS:
            with config(name):
                first = solve(plan_mask(first_mask, grid, start, goal, radius), grid, start, goal,
                              terminal_radius=radius)
                planners[name] = Replanner(first, mask=first_mask)
        rows: dict[str, list[tuple[float, float]]] = {name: [] for name in CONFIGS}
        its: dict[str, list[int]] = {name: [] for name in CONFIGS}
        for mask, p in seq:
            for name in CONFIGS:
                with config(name):
                    out, w, c = timed(lambda rp=planners[name], m=mask, q=p, d=defer: rp.resolve(m, q, defer_remedy=d))
                rows[name].append((w, c))
                if out.field is not None:
                    its[name].append(out.field.info.iterations)
        report(f"re-solves (Replanner.resolve, {title}) median [ms]:", rows,
               {k: f"CG iterations median {np.median(v):.0f} mean {np.mean(v):.2f}" for k, v in its.items()})

    # 2. and 3.: PCG alone and per cycle, on fresh hierarchies of every k-th mask
    pcg_rows: dict[str, list[tuple[float, float]]] = {name: [] for name in CONFIGS}
    pcg_its: dict[str, list[int]] = {name: [] for name in CONFIGS}
    coarse_rows: dict[str, list[tuple[float, float]]] = {name: [] for name in CONFIGS}
    vc_rows: dict[str, list[tuple[float, float]]] = {name: [] for name in CONFIGS}
    sizes: dict[str, list[int]] = {}
    rng = np.random.default_rng(0)
    with one_blas_thread():
        for mask, p in seq[:: args.every]:
            try:
                prob, _, _ = build_problem(plan_mask(mask, grid, p, goal, radius), grid, p, goal,
                                           terminal_radius=radius)
            except Exception:  # the robot's cells overlap the goal's: the re-planner's other path
                continue
            u, cx, cy, dg, rhs = prob.stencil()
            for name in CONFIGS:
                with config(name):
                    gm = G.GMG(G.Level(u, cx, cy, dg))
                    if gm.graph is None or gm.fine is None:
                        continue
                    sizes[name] = gm.sizes
                    (_, it, res), w, c = timed(lambda gm=gm, rhs=rhs: G.pcg(gm, rhs, None, 1e-10))
                    assert res <= 1e-10
                    pcg_rows[name].append((w, c))
                    pcg_its[name].append(it)
                    g = gm.graph
                    bg = rng.standard_normal(g.levels[0].n)
                    B32 = gm.fine.to_packed(np.where(u, rng.standard_normal(u.shape), 0.0), np.float32)
                    for rows_, fn in ((coarse_rows, lambda g=g, bg=bg: g.cycle(bg)),
                                      (vc_rows, lambda gm=gm, B32=B32: gm.fine.vcycle(gm, B32))):
                        ts = []
                        for _ in range(max(1, args.reps // 10)):
                            _, w, c = timed(lambda fn=fn: [fn() for _ in range(10)])
                            ts.append((w / 10, c / 10))
                        rows_[name].append(tuple(np.median(np.asarray(ts), axis=0)))
    for name in CONFIGS:
        print(f"  {name:11} levels (unknowns): {sizes.get(name)}")
    report(f"PCG alone, {len(pcg_rows['before'])} fresh hierarchies, median [ms]:", pcg_rows,
           {k: f"iterations mean {np.mean(v):.2f}" for k, v in pcg_its.items()})
    report("the coarse solve (one graph.cycle) median [ms]:", coarse_rows)
    report("one preconditioner application (fine V-cycle and all below) median [ms]:", vc_rows)
    print("target (tests/bench/bench_sensing.py): re-solve median <= 15 ms at 256^2")
    return 0


if __name__ == "__main__":
    sys.exit(main())
