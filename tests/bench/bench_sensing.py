"""Sensor-based planning benchmark (on demand, not collected by pytest):

    python tests/bench/bench_sensing.py [--n 256] [--duration 60] [--skip-resolve]

1. **Re-solve after a sensor update** at n x n: a kinematic robot with a 3 m, 180-ray lidar at
   10 Hz drives the paper room (docs/reference-room.md, 10 m at n cells, inflate 1.5 cells); every
   re-solve of the run (a changed belief mask, warm-started from the previous field, its source
   kept at the start: hpfviz.field.replan) is timed.  Then the run's masks are replayed through
   the re-planner as the run uses it (source kept, remedy deferred), re-planners with the source
   at the robot and the remedy at once (warm start + the coarse solve reused; hierarchy rebuilt
   every time), and cold solves from the robot (no warm start, no reuse) of every fourth mask,
   interleaved in the same process; wall and CPU medians.  Target: median <= 15 ms at 256^2.
2. **A sensed run against the same run with full knowledge**: NADF (unit scaling) for
   ``--duration`` s of simulated time (or until it arrives), sensed and known-map, both in the
   Python fixed-step engine (the sensed loop runs there); the known-map run in the compiled
   kernel is printed too.  Target: sensed <= 3x the known-map run.

Both parts also run the re-planner with the flatness remedy's direct path (every nested
sub-problem by its own sparse LU, ``relative_faces(method="direct")``: the remedy before its fast
path), in the same process, as the baseline of the remedy's speed-up.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import sys
import time

import numpy as np


def machine() -> str:
    try:
        load = "load avg {:.1f} {:.1f} {:.1f}".format(*os.getloadavg())
    except OSError:
        load = ""
    return f"{platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}; {load}"


def room(n: int):
    from hpfviz import limits
    from hpfviz.scenario import load_scenario, parse_scenario

    limits.MAX_CELLS = max(limits.MAX_CELLS, n * n)
    d = json.loads(load_scenario("paper-room").model_dump_json())
    h = d["world"]["width"] / n
    d["world"]["resolution"] = h
    d["field"]["inflate"] = 1.5 * h
    d["sensor"] = {"kind": "lidar", "range": 3.0, "rays": 180, "rate_hz": 10.0}
    return parse_scenario(json.dumps(d))


@contextlib.contextmanager
def direct_remedy():
    """Solves inside use the flatness remedy's direct path (one sparse LU per nested sub-problem)."""
    import hpfviz.field.deferred as D
    import hpfviz.field.engine as E

    inner = E.relative_faces
    E.relative_faces = D.relative_faces = lambda prob, V, Fx, Fy, **kw: inner(prob, V, Fx, Fy, method="direct")
    try:
        yield
    finally:
        E.relative_faces = D.relative_faces = inner


def resolve_bench(n: int) -> None:
    from hpfviz.field.engine import solve
    from hpfviz.field.replan import Replanner, plan_mask
    from hpfviz.sensing import OCCUPIED, replay
    from hpfviz.sim import simulate

    sc = room(n)
    t0 = time.perf_counter()
    r = simulate(sc, "kinematic", {"scaling": "unit", "a": 0.5}, duration=120.0)
    wall = time.perf_counter() - t0
    ms = np.asarray(r.history.resolve_ms)
    print(f"re-solve at {n}^2 over one run ({r.status} at {r.metrics['duration_s']:.1f} s, {len(ms)} re-solves, "
          f"run wall {wall:.1f} s): in-run median {np.median(ms):.1f} ms, p95 {np.percentile(ms, 95):.1f} ms")
    # the run's masks and positions, replayed through three re-planners side by side (interleaved, so
    # the machine's load hits them alike): the default (warm start + reused coarse solve), warm
    # start alone (hierarchy rebuilt), and cold solves (neither) of every fourth mask
    grid, radius, goal = sc.grid(), sc.terminal_radius(), tuple(sc.goal)
    seq = []
    for t in r.history.replan_times:
        mask = replay(r.history.belief_shape, r.history.diffs, until=t) == OCCUPIED
        p = r.positions[int(np.searchsorted(r.t, t))]
        seq.append((mask, (float(p[0]), float(p[1]))))
    first_mask = replay(r.history.belief_shape, r.history.diffs, until=0.0) == OCCUPIED
    start = tuple(sc.start)
    first = solve(plan_mask(first_mask, grid, start, goal, radius), grid, start, goal, terminal_radius=radius)
    reuse = Replanner(first, mask=first_mask)
    rebuild = Replanner(first, mask=first_mask, hierarchy=None)
    deferred = Replanner(first, mask=first_mask, source="start")  # as the sensed loop in a static world
    direct = Replanner(first, mask=first_mask)
    out: dict[str, list[tuple[float, float]]] = {"as in a run (remedy deferred)": [], "warm + reused hierarchy": [],
                                                  "warm, hierarchy rebuilt": [], "same, direct remedy": [],
                                                  "cold": []}
    # "as in a run": the source kept at the start, the remedy deferred; the others put the source at
    # the robot and run the remedy at once (the cold solves too)
    for k, (mask, p) in enumerate(seq):
        for label, rp, defer in (("as in a run (remedy deferred)", deferred, True),
                                 ("warm + reused hierarchy", reuse, False),
                                 ("warm, hierarchy rebuilt", rebuild, False),
                                 ("same, direct remedy", direct, False)):
            with direct_remedy() if rp is direct else contextlib.nullcontext():
                w, c = time.perf_counter(), time.process_time()
                rp.resolve(mask, p, defer_remedy=defer)
                out[label].append((1e3 * (time.perf_counter() - w), 1e3 * (time.process_time() - c)))
        if k % 4 == 0:
            w, c = time.perf_counter(), time.process_time()
            solve(plan_mask(mask, grid, p, goal, radius), grid, p, goal, terminal_radius=radius)
            out["cold"].append((1e3 * (time.perf_counter() - w), 1e3 * (time.process_time() - c)))
    cold_wall = np.median([x[0] for x in out["cold"]])
    print(f"the same {len(seq)} masks replayed ({machine().split('; ')[-1]}), median wall / cpu [ms]:")
    for label, v in out.items():
        a = np.asarray(v)
        wall_ms, cpu_ms = np.median(a[:, 0]), np.median(a[:, 1])
        print(f"  {label:30} {wall_ms:7.1f} / {cpu_ms:6.1f}   p95 wall {np.percentile(a[:, 0], 95):7.1f}"
              f"   wall vs cold {wall_ms / cold_wall:.2f}")
    h = reuse.hierarchy
    print(f"  coarse solve built {h.built}, reused {h.reused} times;   target: warm median <= 15 ms")


def run_bench(n: int, duration: float) -> None:
    from hpfviz.sim import simulate

    sc = room(n)
    known = sc.model_copy(update={"sensor": None})
    ctrl = ("nadf", {"scaling": "unit"})
    out = {}
    cpu = {}
    runs = (("sensed", sc, "python"), ("sensed, direct remedy", sc, "python"), ("known", known, "python"),
            ("known compiled", known, "auto"))
    for label, s, engine in runs:
        t0, c0 = time.perf_counter(), time.process_time()
        with direct_remedy() if "direct" in label else contextlib.nullcontext():
            r = simulate(s, *ctrl, duration=duration, engine=engine)
        out[label] = (time.perf_counter() - t0, r)
        cpu[label] = time.process_time() - c0
        med = r.metrics["resolve_ms_median"]
        print(f"{label:21} {out[label][0]:7.2f} s wall, {cpu[label]:6.2f} s cpu for {r.metrics['duration_s']:.1f} s "
              f"simulated ({r.status}); replans {r.metrics['replans']}, re-solve median "
              f"{'-' if med is None else f'{med:.1f} ms'}", flush=True)
    per = {k: v[0] / max(v[1].metrics["duration_s"], 1e-9) for k, v in out.items()}
    per_cpu = {k: cpu[k] / max(v[1].metrics["duration_s"], 1e-9) for k, v in out.items()}
    print(f"cost per simulated second ({machine().split('; ')[-1]}): sensed / known (python) = "
          f"{per['sensed'] / per['known']:.2f}x wall, {per_cpu['sensed'] / per_cpu['known']:.2f}x cpu (target <= 3x); "
          f"sensed / known (compiled) = {per['sensed'] / per['known compiled']:.0f}x wall; with the direct remedy "
          f"{per['sensed, direct remedy'] / per['known']:.2f}x wall, "
          f"{per_cpu['sensed, direct remedy'] / per_cpu['known']:.2f}x cpu")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--skip-resolve", action="store_true", help="only the run comparison (part 2)")
    args = ap.parse_args(argv)
    print("machine:", machine())
    from hpfviz.field.engine import warm_up

    warm_up()
    simulate_once = room(64)
    from hpfviz.sim import simulate

    simulate(simulate_once, "kinematic", duration=1.0)  # the lidar's and the belief's kernels
    # the compiled stepper's kernel (its first call compiles it when numba has no cache for this checkout)
    simulate(simulate_once.model_copy(update={"sensor": None}), "nadf", {"scaling": "unit"}, duration=1.0,
             engine="auto")
    if not args.skip_resolve:
        resolve_bench(args.n)
    run_bench(args.n, args.duration)
    return 0


if __name__ == "__main__":
    sys.exit(main())
