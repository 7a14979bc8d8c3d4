"""Exact streamlines of a whole MovingAI .scen: Pollock's cell-by-cell trace against the RK2 trace.

Run on demand:  python tests/bench/bench_trace.py [--map M --scen S]
(default: ../shared/maps/random-32-32-20 when present, else the shipped tests/data map).

Each query has its own goal and so its own field: the fields are solved first (timed apart),
then every query is traced exactly (``Field.trace_exact``) and, as the baseline in the same run,
with normalised RK2 steps of h/2 (``Field.trace_many(method="rk2")``).  Prints the total trace
times, their ratio, how many traces reached, and the machine.  No assertion: timing claims live
here only.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    from hpfviz.field import solve_field
    from hpfviz.scenario.maps import load_scen, load_target

    shared = ROOT / ".." / "shared" / "maps"
    default = (shared / "random-32-32-20.map", shared / "random-32-32-20-random-1.scen")
    if not default[0].exists():
        default = (ROOT / "tests/data/random-40-40-22.map", ROOT / "tests/data/random-40-40-22.scen")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--map", default=str(default[0]))
    ap.add_argument("--scen", default=str(default[1]))
    a = ap.parse_args()
    n = len(load_scen(a.scen))
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    t0 = time.perf_counter()
    fields = [solve_field(load_target(a.map, scen=a.scen, index=i)) for i in range(n)]
    t_solve = time.perf_counter() - t0
    fields[0].trace_exact()  # compile / load the kernels before timing
    fields[0].trace_many(np.array([fields[0].start]), method="rk2")
    t0 = time.perf_counter()
    exact = [f.trace_exact() for f in fields]
    t_exact = time.perf_counter() - t0
    t0 = time.perf_counter()
    rk2 = [f.trace_many(np.array([f.start]), method="rk2") for f in fields]
    t_rk2 = time.perf_counter() - t0
    cells = sum(len(tr.cells) for tr in exact)
    print(f"{n} queries of {Path(a.scen).name}: fields solved in {t_solve:.2f} s")
    print(f"exact (Pollock) traces : {t_exact:.3f} s, {sum(tr.reached for tr in exact)}/{n} reached, "
          f"{cells} cell crossings ({1e6 * t_exact / max(cells, 1):.2f} us each)")
    print(f"RK2 traces (baseline)  : {t_rk2:.3f} s, {sum(int(b.reached[0]) for b in rk2)}/{n} reached")
    print(f"ratio RK2 / exact      : {t_rk2 / t_exact:.1f}x")


if __name__ == "__main__":
    main()
