"""The sensed loop's own costs, against the known-map run in the same process (on demand, not
collected by pytest):

    python tests/bench/bench_sensed_loop.py [--n 256] [--duration 60] [--repeat 7]

1. **Scans and belief updates**: the lidar-sensed NADF run in the paper room at n x n (the run of
   tests/bench/bench_sensing.py, part 2) is simulated once and every scan kept; then the scans
   are cast again from the same poses (``cast``) and folded into fresh beliefs
   (``Belief.update``), ``--repeat`` times, interleaved with runs of the same scenario with full
   knowledge (no sensor) in the same Python engine.  Printed: the median CPU / wall per scan,
   and what the scans and updates of one simulated second cost as a fraction of one simulated
   second of the known-map run (the sensed run's budget: <= 3x that run in all).
2. **Per step**: the re-planned field's sampler with its flatness remedy pending
   (``DeferredGuidance.guidance``, 4 calls per RK4 step) against the plain sampler of the same
   field (``GridGuidance.guidance``), interleaved; and, in the moving-crowd preset (full
   knowledge, moving obstacles, re-planned at ``replan_hz``), the CPU of ``before_step``
   outside its re-plans per simulated second against the run's stepping.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_sensing import machine, room  # noqa: E402


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def scans_bench(n: int, duration: float, repeat: int) -> None:
    import hpfviz.sensing.belief as belief_mod
    from hpfviz.sensing import Belief, cast
    from hpfviz.sim import simulate
    from hpfviz.sim.sensed import world_of

    sc = room(n)
    known = sc.model_copy(update={"sensor": None})
    ctrl = ("nadf", {"scaling": "unit"})
    scans = []
    real = belief_mod.Belief.update

    def keep(self, scan):
        scans.append(scan)
        return real(self, scan)

    belief_mod.Belief.update = keep
    try:
        sensed = simulate(sc, *ctrl, duration=duration, engine="python")
    finally:
        belief_mod.Belief.update = real
    spec, world, grid = sc.sensor.to_spec(), world_of(sc), sc.grid()
    assert world is not None
    inflate = float(sc.field.inflate)
    sim_s = sensed.metrics["duration_s"]
    print(f"sensed run: {sensed.status} at {sim_s:.2f} s, {len(scans)} scans, {sensed.metrics['replans']} re-plans")

    def cast_all():
        rng = np.random.default_rng(0)
        for s in scans:
            cast(spec, (s.origin[0], s.origin[1], s.heading), world, rng, s.t)

    def update_all():
        b = Belief.for_lidar(grid, spec, inflate, (world.width, world.height))
        for s in scans:
            b.update(s)

    rows: dict[str, list[tuple[float, float]]] = {"cast": [], "update": [], "known": []}
    known_s = 0.0
    for _ in range(repeat):
        _, w, c = timed(cast_all)
        rows["cast"].append((w, c))
        _, w, c = timed(update_all)
        rows["update"].append((w, c))
        r, w, c = timed(lambda: simulate(known, *ctrl, duration=duration, engine="python"))
        rows["known"].append((w, c))
        known_s = r.metrics["duration_s"]
    med = {k: np.median(np.asarray(v), axis=0) for k, v in rows.items()}
    known_per_s = med["known"] / known_s  # (wall, cpu) per simulated second of the known-map run
    print(f"median of {repeat}, wall / cpu ({machine().split('; ')[-1]}):")
    for k in ("cast", "update"):
        per_scan = 1e6 * med[k] / len(scans)
        frac = (med[k] / sim_s) / known_per_s
        print(f"  {k:8} {per_scan[0]:7.1f} / {per_scan[1]:7.1f} us per scan; per simulated second "
              f"{frac[0]:.3f}x / {frac[1]:.3f}x the known-map run's cost per simulated second")
    print(f"  known-map run {1e3 * known_per_s[0]:.2f} / {1e3 * known_per_s[1]:.2f} ms per simulated second "
          f"({known_s:.2f} s simulated)")


def sampler_bench(repeat: int) -> None:
    from hpfviz.field.engine import solve_field
    from hpfviz.field.replan import Replanner
    from hpfviz.sim.context import GridGuidance
    from hpfviz.sim.sensed import DeferredGuidance

    sc = room(256)
    field = solve_field(sc)
    mask = np.asarray(sc.static_occupancy(), dtype=bool).copy()
    mask[100:104, 60:64] = True  # a discovered block: a re-plan with its flatness remedy pending
    r = Replanner(field).resolve(mask, (2.0, 2.0), defer_remedy=True)
    if r.deferred is None or r.deferred.touched is None:
        print("sampler: this re-plan has no pending remedy; nothing measured")
        return
    deferred = DeferredGuidance(r.deferred, lambda: GridGuidance(field))
    plain = GridGuidance(field)
    rng = np.random.default_rng(1)
    pts = [p[None, :] for p in rng.uniform(0.2, 9.8, (2000, 2))]
    pts = [p for p in pts if not deferred._cell_touched(float(p[0, 0]), float(p[0, 1]))]
    out: dict[str, list[float]] = {"deferred": [], "plain": []}
    for _ in range(repeat):
        for label, s in (("deferred", deferred), ("plain", plain)):
            c = time.process_time()
            for _ in range(5):
                for p in pts:
                    s.guidance(p)
            out[label].append(1e6 * (time.process_time() - c) / (5 * len(pts)))
    d, p = np.median(out["deferred"]), np.median(out["plain"])
    assert deferred._full is None  # never completed: every point lay outside the remedy's cells
    print(f"sampler per call (cpu, median of {repeat}): pending remedy {d:.2f} us, plain {p:.2f} us, ratio {d / p:.2f}")


def movers_bench(repeat: int) -> None:
    import hpfviz.sim.sensed as sensed
    from hpfviz.scenario import load_scenario
    from hpfviz.sim import simulate

    sc = load_scenario("moving-crowd")
    acc = {"before": 0.0, "replan": 0.0}
    before, replan = sensed.SensedStepper.before_step, sensed.SensedStepper._replan

    def wrap(fn, key):
        def inner(self, *a):
            c = time.process_time()
            try:
                return fn(self, *a)
            finally:
                acc[key] += time.process_time() - c
        return inner

    sensed.SensedStepper.before_step = wrap(before, "before")
    sensed.SensedStepper._replan = wrap(replan, "replan")
    rows = []
    try:
        for _ in range(repeat):
            acc["before"] = acc["replan"] = 0.0
            r, _, cpu = timed(lambda: simulate(sc, "nadf", {"scaling": "unit"}, duration=30.0, engine="python"))
            sim_s = r.metrics["duration_s"]
            own = acc["before"] - acc["replan"]
            rows.append((own / sim_s, (cpu - acc["before"]) / sim_s, acc["replan"] / sim_s))
    finally:
        sensed.SensedStepper.before_step, sensed.SensedStepper._replan = before, replan
    own, rest, rep = np.median(np.asarray(rows), axis=0)
    print(f"moving-crowd ({r.status} at {sim_s:.2f} s, {r.metrics['replans']} re-plans), cpu per simulated second, "
          f"median of {repeat}: before_step outside re-plans {1e3 * own:.2f} ms, re-plans {1e3 * rep:.2f} ms, "
          f"everything else {1e3 * rest:.2f} ms; before_step's own / everything else = {own / rest:.3f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    print("machine:", machine())
    from hpfviz.field.engine import warm_up
    from hpfviz.sim import simulate

    warm_up()
    small = room(64)
    simulate(small, "nadf", {"scaling": "unit"}, duration=5.0, engine="python")  # the lidar's and belief's kernels
    scans_bench(args.n, args.duration, args.repeat)
    sampler_bench(args.repeat)
    movers_bench(max(3, args.repeat // 2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
