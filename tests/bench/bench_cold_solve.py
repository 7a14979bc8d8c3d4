"""Cold 1024² Neumann solve: where the time goes, this checkout against a baseline (on demand, not
collected by pytest):

    python tests/bench/bench_cold_solve.py [--baseline PATH] [--rounds 3] [--reps 5] [--kinds cluttered maze]

The call timed is the one of ``tests/bench/bench_field.py --sizes 1024 --solvers gmg``:
``solve_field(scenario, method="gmg", flatness="none")`` on the cluttered room (and the maze) at
1024², after a warm-up.  Each solve's parts are timed by wrappers around the functions that do
them (CPU seconds, ``time.process_time``; a part called inside another is counted in both, and a
recursive part only at its outermost call).  ``--baseline`` is another checkout of hpfviz (for
example a worktree of main): its workers and this checkout's alternate, ``--rounds`` times each,
``--reps`` solves per worker, so both see the same machine load; the table gives the medians over
all solves and the ratio baseline / this.  Without it only this checkout is measured.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

HERE = Path(__file__).resolve().parent
FAULTS = " [page faults]"
ROOT = HERE.parent.parent

# (row label, module, attribute[, class attribute]) -- parts missing in a checkout are skipped
PARTS = [
    ("problem (build_problem)", "hpfviz.field.engine", "build_problem"),
    ("solve_problem", "hpfviz.field.engine", "solve_problem"),
    ("  stencil", "hpfviz.field.problem", "Problem", "stencil"),
    ("  multigrid setup (GMG)", "hpfviz.field.gmg", "GMG"),
    ("  PCG", "hpfviz.field.gmg", "pcg"),
    ("    fine sweeps", "hpfviz.field.gmg_fine", ("sweep", "sweep_from_zero")),
    ("    fine restriction", "hpfviz.field.gmg_fine", ("residual_restrict", "residual_restrict_packed")),
    ("    coarse levels (V-cycle below the fine level)", "hpfviz.field.gmg", "GMG", "vcycle"),
    ("    coarse levels (V-cycle below the fine level)", "hpfviz.field.gmg_fine", "PackedLevel", "vcycle_packed"),
    ("      coarse sweeps", "hpfviz.field.gmg_fine", ("sweep_g", "sweep_g_from_zero")),
    ("    prolongation (all levels)", "hpfviz.field.gmg_fine", ("prolong_add", "prolong_add_packed")),
    ("    CG vector kernels", "hpfviz.field.gmg_fine",
     ("update_xr", "apply_dot", "update_p", "dot32", "update_p_apply_dot")),
    ("    pack / unpack (all levels)", "hpfviz.field.gmg_fine", ("pack", "unpack", "pack_masked")),
    ("face fluxes", "hpfviz.field.engine", "face_flux"),
    ("raw gradient stats", "hpfviz.field.engine", ("raw_stats", "flux_stats")),
    ("faces (build_faces)", "hpfviz.field.engine", "build_faces"),
    ("centre values", "hpfviz.field.engine", "centre_values"),
    ("magnitudes", "hpfviz.field.engine", "magnitudes"),
]


def worker(kind: str, reps: int) -> None:
    import importlib

    sys.path.insert(0, str(HERE))
    from bench_field import scenario

    from hpfviz.field import solve_field

    acc: dict[str, float] = defaultdict(float)
    depth: dict[str, int] = defaultdict(int)  # a part's calls under way (only the outermost is timed)

    def wrap(owner: object, name: str, label: str) -> None:
        f = getattr(owner, name, None)
        if f is None:
            return
        def timed(*a: object, **k: object) -> object:
            if depth[label]:
                return f(*a, **k)
            depth[label] += 1
            t, r0 = time.process_time(), resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            try:
                return f(*a, **k)
            finally:
                acc[label] += time.process_time() - t
                acc[label + FAULTS] += resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0
                depth[label] -= 1

        setattr(owner, name, timed)

    from hpfviz.field.engine import warm_up

    warm_up()  # every compiled kernel, as bench_field.py
    for kd in ("cluttered", "maze"):
        solve_field(scenario(kd, 256), method="gmg")
    sc = scenario(kind, 1024)
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    t, w = time.process_time(), time.perf_counter()
    solve_field(sc, method="gmg", flatness="none")  # as bench_field.py times it: the process's first at 1024²
    first = {"first 1024² solve of the process (wall)": time.perf_counter() - w,
             "first 1024² solve of the process (CPU)": time.process_time() - t,
             "first: page faults": resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0.ru_minflt}
    todo = []  # every owner looked up before any wrapping (a class may be wrapped as a part too)
    for label, mod, attr, *sub in PARTS:
        owner = importlib.import_module(mod)
        names = attr if isinstance(attr, tuple) else (attr,)
        if sub:
            owner, names = getattr(owner, attr), (sub[0],)
        todo += [(owner, n, label) for n in names]
    for owner, n, label in todo:
        wrap(owner, n, label)
    out = []
    for _ in range(reps):
        acc.clear()
        r0 = resource.getrusage(resource.RUSAGE_SELF)
        t, w = time.process_time(), time.perf_counter()
        f = solve_field(sc, method="gmg", flatness="none")
        row = {"whole call (wall)": time.perf_counter() - w, "whole call (CPU)": time.process_time() - t}
        r1 = resource.getrusage(resource.RUSAGE_SELF)
        row["  of which system (page faults: memory first touched)"] = r1.ru_stime - r0.ru_stime
        row["page faults (count)"] = r1.ru_minflt - r0.ru_minflt
        row.update(acc)
        row["iterations"] = f.info.iterations
        row["residual"] = f.info.residual
        out.append(row)
    out[0].update(first)
    print(json.dumps(out))


def run(path: Path, kind: str, reps: int) -> list[dict[str, float]]:
    env = dict(os.environ, PYTHONPATH=str(path))
    r = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", kind, "--reps", str(reps)],
                       env=env, cwd=str(path), capture_output=True, text=True, check=True)
    return list(json.loads(r.stdout.strip().splitlines()[-1]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--baseline", type=Path, help="another hpfviz checkout to compare with")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--kinds", nargs="+", default=["cluttered", "maze"])
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker, args.reps)
        return 0
    sides = [("this", ROOT)] + ([("baseline", args.baseline.resolve())] if args.baseline else [])
    print(f"load avg {' '.join(f'{x:.1f}' for x in os.getloadavg())}; " + ", ".join(f"{n}: {p}" for n, p in sides))
    for kind in args.kinds:
        samples: dict[str, list[dict[str, float]]] = {n: [] for n, _ in sides}
        for r in range(args.rounds):
            for n, p in sides if r % 2 == 0 else sides[::-1]:
                samples[n] += run(p, kind, args.reps)
        labels = ["whole call (wall)", "whole call (CPU)", "  of which system (page faults: memory first touched)",
                  *dict.fromkeys(p[0] for p in PARTS), "page faults (count)"]
        firsts = ["first 1024² solve of the process (wall)", "first 1024² solve of the process (CPU)",
                  "first: page faults"]
        print(f"\n{kind} 1024², flatness none: the first 1024² solve of each worker process, medians over "
              f"{args.rounds}")
        for lab in firsts:
            med = {n: statistics.median(s[lab] for s in samples[n] if lab in s) for n in samples}
            fmt = "10.0f" if "faults" in lab else "10.4f"
            line = f"{lab:50}" + "".join(f"{med[n]:{fmt}}" for n, _ in sides)
            if args.baseline and med["this"] > 0:
                line += f"  {med['baseline'] / med['this']:8.2f}x"
            print(line)
        print(f"then {args.reps} more solves in each, medians over {args.rounds * args.reps} (CPU s unless wall)")
        head = f"{'part':50}" + "".join(f"{n:>10}" for n, _ in sides) + ("  baseline/this" if args.baseline else "")
        print(head + "  page faults" + "".join(f"{n:>9}" for n, _ in sides))
        for lab in labels:
            med = {n: statistics.median(s.get(lab, 0.0) for s in samples[n]) for n in samples}
            flt = {n: statistics.median(s.get(lab + FAULTS, 0) for s in samples[n]) for n in samples}
            if not any(med.values()):
                continue
            fmt = "10.0f" if lab.startswith("page faults") else "10.4f"
            line = f"{lab:50}" + "".join(f"{med[n]:{fmt}}" for n, _ in sides)
            if args.baseline:
                line += f"  {med['baseline'] / med['this']:8.2f}x    " if med["this"] > 0 else " " * 15
            if any(flt.values()):
                line += "".join(f"{flt[n]:9.0f}" for n, _ in sides)
            print(line)
        for n in samples:
            its = sorted({int(s["iterations"]) for s in samples[n]})
            res = max(s["residual"] for s in samples[n])
            print(f"  {n}: iterations {its}, max relative residual {res:.1e}")
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"\nload avg {load} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
