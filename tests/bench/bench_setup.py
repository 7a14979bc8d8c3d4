"""The multigrid's per-re-plan setup and the CG's setup/teardown, against a baseline revision (on demand,
not collected by pytest):

    python tests/bench/bench_setup.py [--base-rev REV] [--n 256] [--duration 60] [--rounds 4]

The sensed NADF run of ``bench_sensing.py`` part 2 (paper room at n x n, 3 m 180-ray lidar at
10 Hz, Python engine) is run once in this tree and every multigrid solve it makes with a kept
hierarchy (``solve_gmg_problem`` with a ``HierarchyCache``: the re-plans) is recorded.  The
recorded solves are then replayed, in turn, by this tree and by ``--base-rev`` (default the
merge base of HEAD and main; exported by
``git archive`` to a temporary directory), each in a fresh worker process, ``--rounds`` times
alternating; each replay first runs once unmeasured (compiled code loaded).  Per solve it takes
wall and CPU time of

* ``solve``: the whole ``solve_gmg_problem`` (the stencil, the hierarchy, the PCG, the field);
* ``cg``: the CG iterations alone (``cg_iterate``, the same code in both);
* ``stencil``: ``Problem.stencil`` (not the multigrid's);
* ``setup``: the rest -- the hierarchy's build, the CG's setup and teardown, the field's assembly.

It prints the medians (over the solves, then over the rounds) and this tree's ratios to the
baseline, and whether both trees gave the same fields, iterations and residuals to the bit.
BLAS is held to one thread, as in the engine's solves.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pickle
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
PARTS = ("solve", "cg", "stencil", "setup")


def capture(n: int, duration: float, path: str) -> None:
    sys.path[:0] = [ROOT, HERE]  # this tree's hpfviz, and bench_sensing
    from bench_sensing import machine, room

    from hpfviz.field import gmg as G
    from hpfviz.field import linear as L
    from hpfviz.field.engine import warm_up
    from hpfviz.sim import simulate

    print("machine:", machine())
    warm_up()
    simulate(room(64), "nadf", {"scaling": "unit"}, duration=5.0, engine="python")
    rec: list[tuple[Any, ...]] = []
    orig = G.solve_gmg_problem

    def recording(prob: Any, x0_grid: Any = None, tol: float = 1e-10, progress: Any = None, cache: Any = None,
                  maxiter: int = 500) -> Any:
        if cache is not None:
            rec.append((prob, None if x0_grid is None else x0_grid.copy(), tol, maxiter))
        return orig(prob, x0_grid, tol, progress, cache, maxiter)

    L.solve_gmg_problem = recording  # type: ignore[assignment]
    try:
        r = simulate(room(n), "nadf", {"scaling": "unit"}, duration=duration, engine="python")
    finally:
        L.solve_gmg_problem = orig
    m = r.metrics
    print(f"sensed run at {n}^2: {r.status}, {m['duration_s']:.2f} s simulated, path {m['path_length_m']!r} m, "
          f"{m['replans']} re-plans; {len(rec)} solves with a kept hierarchy recorded")
    with open(path, "wb") as f:
        pickle.dump(rec, f)


def worker(path: str) -> None:
    """Replay the recorded solves (in the tree on ``PYTHONPATH``); JSON of the timings on stdout."""
    import hpfviz

    assert os.path.dirname(os.path.dirname(os.path.abspath(hpfviz.__file__))) == os.path.abspath(os.getcwd())
    from hpfviz.field import gmg as G
    from hpfviz.field import gmg_fine as F
    from hpfviz.field import problem as P
    from hpfviz.field.engine import warm_up
    from hpfviz.field.solvers import one_blas_thread

    with open(path, "rb") as f:
        rec = pickle.load(f)
    acc: dict[str, float] = {"cg_w": 0.0, "cg_c": 0.0, "st_w": 0.0, "st_c": 0.0}

    def timed(f: Any, key: str) -> Any:
        def g(*a: Any, **k: Any) -> Any:
            w, c = time.perf_counter(), time.process_time()
            out = f(*a, **k)
            acc[key + "_w"] += time.perf_counter() - w
            acc[key + "_c"] += time.process_time() - c
            return out
        return g

    F.cg_iterate = timed(F.cg_iterate, "cg")  # type: ignore[assignment]
    G.cg_iterate = timed(G.cg_iterate, "cg")  # type: ignore[assignment]
    P.Problem.stencil = timed(P.Problem.stencil, "st")  # type: ignore[method-assign]
    warm_up()
    out: dict[str, Any] = {}
    with one_blas_thread():
        for measured in (False, True):
            cache = G.HierarchyCache()
            rows = []
            h = hashlib.sha256()
            its = []
            for prob, x0, tol, maxiter in rec:
                for k in acc:
                    acc[k] = 0.0
                w, c = time.perf_counter(), time.process_time()
                V, extra = G.solve_gmg_problem(prob, x0, tol, cache=cache, maxiter=maxiter)
                w, c = time.perf_counter() - w, time.process_time() - c
                assert extra["residual"] <= tol
                rows.append((w, c, acc["cg_w"], acc["cg_c"], acc["st_w"], acc["st_c"]))
                h.update(V.tobytes())
                h.update(np.float64(extra["residual"]).tobytes())
                its.append(int(extra["iterations"]))
            if measured:
                a = 1e3 * np.asarray(rows)
                parts = {"solve": a[:, 0:2], "cg": a[:, 2:4], "stencil": a[:, 4:6],
                         "setup": a[:, 0:2] - a[:, 2:4] - a[:, 4:6]}
                out = {"median": {k: np.median(v, axis=0).tolist() for k, v in parts.items()},
                       "total": float(a[:, 0].sum()), "hash": h.hexdigest(), "iterations": sum(its),
                       "built": cache.built, "reused": cache.reused}
    print(json.dumps(out))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base-rev", default=None, help="default: the merge base of HEAD and main")
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        rec = os.path.join(tmp, "solves.pkl")
        capture(args.n, args.duration, rec)
        base = os.path.join(tmp, "base")
        os.mkdir(base)
        git = ["git", "-C", ROOT]
        base_rev = args.base_rev or subprocess.run(git + ["merge-base", "HEAD", "main"], check=True,
                                                   capture_output=True, text=True).stdout.strip()
        rev = subprocess.run(git + ["rev-parse", "--short", base_rev], check=True, capture_output=True,
                             text=True).stdout.strip()
        tar = subprocess.run(git + ["archive", rev, "hpfviz"], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", base], input=tar, check=True)
        trees = {f"base {rev}": base, "this tree": ROOT}
        results: dict[str, list[dict[str, Any]]] = {k: [] for k in trees}
        for r in range(args.rounds):
            for name, tree in trees.items():
                env = dict(os.environ, PYTHONPATH=tree)
                p = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker", rec], cwd=tree, env=env,
                                   check=True, capture_output=True, text=True)
                results[name].append(json.loads(p.stdout.strip().splitlines()[-1]))
            print(f"  round {r + 1}/{args.rounds} done")
    names = list(trees)
    print(f"median per solve [ms] (over the solves, then the {args.rounds} rounds), wall / cpu:")
    med = {n: {k: np.median([x["median"][k] for x in results[n]], axis=0) for k in PARTS} for n in names}
    for k in PARTS:
        b, t = med[names[0]][k], med[names[1]][k]
        print(f"  {k:8} base {b[0]:7.4f} / {b[1]:7.4f}   this {t[0]:7.4f} / {t[1]:7.4f}   "
              f"ratio wall {t[0] / b[0]:.3f}, cpu {t[1] / b[1]:.3f}   (this - base: wall {t[0] - b[0]:+.4f} ms)")
    tot = {n: float(np.median([x["total"] for x in results[n]])) for n in names}
    print(f"  all solves, wall [ms]: base {tot[names[0]]:.1f}, this {tot[names[1]]:.1f} "
          f"(ratio {tot[names[1]] / tot[names[0]]:.3f})")
    same = len({x["hash"] for n in names for x in results[n]}) == 1
    its = {n: results[n][0]["iterations"] for n in names}
    print(f"  fields, residuals identical to the bit in both trees and every round: {same}; CG iterations "
          f"{its}; coarse built/reused {[(results[n][0]['built'], results[n][0]['reused']) for n in names]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
