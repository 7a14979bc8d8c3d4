"""The flatness remedy's cost in sensed re-solves (on demand, not collected by pytest):

    python tests/bench/bench_flatness.py [--n 256] [--duration 60]

A lidar-sensed NADF run in the paper room at n x n (the run of tests/bench/bench_sensing.py,
part 2) is simulated once; the inputs of the flatness remedy of every re-plan (the solved
problem, its potential and raw faces; the run itself defers most remedies,
hpfviz.field.deferred) are kept.  They are then replayed in order, interleaved in one process:

* ``direct``: every nested sub-problem by its own sparse LU (the remedy before the fast path);
* ``auto``: multigrid for large sub-problems, LU factors kept by a RemedyCache (what the
  Replanner runs).

Printed: total and median CPU / wall per remedy, the CPU per part (multigrid setup and CG, LU
factors built, LU solves of cached factors, the rest of the remedy), the ratio auto / direct,
and the largest face difference between the two relative to the scale of the level each face
was taken from.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_sensing import machine, room  # noqa: E402


def capture(n: int, duration: float) -> list[tuple]:
    """The remedy inputs of every re-plan of the run: its solves (the re-planner defers the remedy,
    so most of them never run it) with their problem, potential and raw faces."""
    import hpfviz.field.replan as R
    from hpfviz.field.sampling import face_flux
    from hpfviz.sim import simulate

    cap = []
    inner = R.solve

    def keep(*a, **kw):
        f = inner(*a, **kw)
        p = f.problem
        Fx, Fy = face_flux(f.potential, p.domain, p.cx, p.cy, f.grid.resolution, p.wall_c, p.wall_value)
        cap.append((p, f.potential.copy(), Fx, Fy))
        return f

    R.solve = keep
    try:
        r = simulate(room(n), "nadf", {"scaling": "unit"}, duration=duration, engine="python")
    finally:
        R.solve = inner
    print(f"sensed NADF run at {n}^2: {r.status} at {r.metrics['duration_s']:.1f} s, {len(cap)} re-plans")
    return cap


class Parts:
    """CPU seconds per part of the remedy, by wrapping its pieces once."""

    def __init__(self) -> None:
        import hpfviz.field.flatness as F
        import hpfviz.field.gmg as G

        self.cpu: dict[str, float] = defaultdict(float)
        for owner, name, label in ((G.GMG, "__init__", "multigrid setup"),
                                   (F, "solve_gmg_problem", "multigrid (setup + CG)"),
                                   (F.RemedyCache, "factor", "LU factors (cached or built)"),
                                   (F, "solve_problem", "LU solves without a cache"),
                                   (F, "_solve_sub", "all nested solves")):
            self._wrap(owner, name, label)

    def _wrap(self, owner, name, label) -> None:
        inner = getattr(owner, name)
        cpu = self.cpu

        def timed(*a, **kw):
            c = time.process_time()
            try:
                return inner(*a, **kw)
            finally:
                cpu[label] += time.process_time() - c

        setattr(owner, name, timed)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--duration", type=float, default=60.0)
    args = ap.parse_args(argv)
    print("machine:", machine())
    from hpfviz.field.engine import warm_up

    warm_up()
    cap = capture(args.n, args.duration)
    import hpfviz.field.flatness as F
    from hpfviz.field.solvers import one_blas_thread

    parts = Parts()
    per: dict[str, dict[str, float]] = {"direct": defaultdict(float), "auto": defaultdict(float)}
    cache = F.RemedyCache()
    t: dict[str, list[tuple[float, float]]] = {"direct": [], "auto": []}
    h = cap[0][0].grid.resolution
    worst = 0.0
    with one_blas_thread():  # as in the solve (engine.solve pins BLAS to one thread)
        F.remedy(*cap[-1], method="auto")  # compile
        F.remedy(*cap[-1], method="direct")
        for a in cap:
            out = {}
            for label in ("direct", "auto"):
                before = dict(parts.cpu)
                w, c = time.perf_counter(), time.process_time()
                out[label] = F.remedy(*a, method=label, cache=cache if label == "auto" else None)
                t[label].append((time.perf_counter() - w, time.process_time() - c))
                for key, v in parts.cpu.items():
                    per[label][key] += v - before.get(key, 0.0)
            d, f = out["direct"], out["auto"]
            for k in (0, 1):
                worst = max(worst, float(np.max(np.abs(d[k] - f[k]) / (np.maximum(d[3 + k], f[3 + k]) / h))))
    n = len(cap)
    print(f"{n} remedies replayed ({machine().split('; ')[-1]}); CPU / wall [ms]:")
    tot = {}
    for label, v in t.items():
        a = 1e3 * np.asarray(v)
        tot[label] = a[:, 1].sum()
        print(f"  {label:7} median {np.median(a[:, 1]):6.1f} / {np.median(a[:, 0]):6.1f}   "
              f"mean {a[:, 1].mean():6.1f} / {a[:, 0].mean():6.1f}   p95 cpu {np.percentile(a[:, 1], 95):6.1f}")
    med = {k: np.median(np.asarray(v)[:, 1]) for k, v in t.items()}
    print(f"  auto / direct: median cpu {med['auto'] / med['direct']:.2f}, total cpu {tot['auto'] / tot['direct']:.2f}")
    print("CPU ms per remedy, by part:")
    keys = ["all nested solves", "multigrid (setup + CG)", "multigrid setup", "LU factors (cached or built)",
            "LU solves without a cache"]
    print(f"  {'part':32} {'direct':>8} {'auto':>8}")
    for key in keys:
        print(f"  {key:32} {1e3 * per['direct'].get(key, 0.0) / n:8.2f} {1e3 * per['auto'].get(key, 0.0) / n:8.2f}")
    for label in ("direct", "auto"):
        rest = tot[label] / n - 1e3 * per[label].get("all nested solves", 0.0) / n
        print(f"  rest of the remedy ({label}): {rest:.2f}")
    print(f"  cache: {cache.hits} factor hits, {cache.misses} built; largest face difference "
          f"{worst:.1e} of its level's scale")
    return 0


if __name__ == "__main__":
    sys.exit(main())
