"""The re-plan's bookkeeping outside the CG solve, against a baseline revision (on demand, not
collected by pytest):

    python tests/bench/bench_replan_book.py [--base e092c1c] [--n 256] [--duration 60]

The sensed NADF run of ``bench_sensing.py`` part 2 (the 256^2 paper room, a 3 m 180-ray lidar at
10 Hz) is run once with this checkout, recording every ``Replanner.resolve`` call (mask, start).
The package at ``--base`` (``git archive`` into a temporary directory, imported as
``hpfviz_base``: every import inside the package is relative) and this checkout then replay the
calls side by side in this one process, call by call (A then B, so the machine's load hits both
alike), each from its own first field and with its own re-planner, as a run does them (the
flatness remedy deferred), followed by the run's sampler (``DeferredGuidance`` / ``GridGuidance``)
and the field's rest point.

Each piece is timed by wrapping the module function the re-plan calls; per re-plan means
(sum / re-plans) and medians, wall and CPU.  ``outside the solve``: ``Replanner.resolve`` less
``solve_gmg_problem`` (the multigrid's own setup and PCG), plus the sampler and the rest point.
Every replayed field is checked to be the same bit for bit in both (potential, faces, descent,
stats, the deferred remedy's reach).
"""

from __future__ import annotations

import argparse
import collections
import importlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT), str(Path(__file__).parent)]  # this checkout's package, whatever is installed
from bench_sensing import machine, room  # noqa: E402


def base_package(rev: str, into: Path) -> Any:
    """The package at ``rev`` as the module ``hpfviz_base``."""
    tar = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "hpfviz"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=tar, check=True)
    (into / "hpfviz").rename(into / "hpfviz_base")
    sys.path.insert(0, str(into))
    return importlib.import_module("hpfviz_base")


class Timers:
    """Wall and CPU time per wrapped function, one list per piece."""

    def __init__(self) -> None:
        self.wall: dict[str, list[float]] = collections.defaultdict(list)
        self.cpu: dict[str, list[float]] = collections.defaultdict(list)
        self.active = False

    def wrap(self, mod: Any, name: str, label: str | None = None) -> None:
        f = getattr(mod, name, None)
        if f is None:
            return
        label = label or name

        def timed(*a: Any, **k: Any) -> Any:
            if not self.active:  # only inside a re-plan (not the checks' reads of lazy fields)
                return f(*a, **k)
            w, c = time.perf_counter(), time.process_time()
            try:
                return f(*a, **k)
            finally:
                self.wall[label].append(time.perf_counter() - w)
                self.cpu[label].append(time.process_time() - c)

        setattr(mod, name, timed)

    def add(self, label: str, w: float, c: float) -> None:
        self.wall[label].append(w)
        self.cpu[label].append(c)


PIECES = {  # module (under the package) -> functions the re-plan calls, in call order
    "field.replan": ["plan_mask", "goal_reachable", "_cleared", "_domain", "defer"],
    "field.engine": ["build_problem", "solve_problem", "face_flux", "flux_stats", "guidance_faces", "build_faces",
                     "LazyStats"],
    "field.linear": ["solve_gmg_problem"],
    "field.problem": ["_stencil_kernel"],  # inside solve_gmg_problem (Problem.stencil)
    "field.sampling": ["cells_of"],  # inside build_faces
}


def instrument(pkg: Any) -> Timers:
    t = Timers()
    for mod, names in PIECES.items():
        m = importlib.import_module(f"{pkg.__name__}.{mod}")
        for name in names:
            t.wrap(m, name)
    return t


def replay(pkg: Any, timers: Timers, sc: Any, calls: list[tuple[np.ndarray, tuple[float, float]]]) -> Any:
    """A generator: one re-plan of ``calls`` (timed into ``timers``) per ``next``, yielding its field."""
    E = importlib.import_module(f"{pkg.__name__}.field.engine")
    RP = importlib.import_module(f"{pkg.__name__}.field.replan")
    S = importlib.import_module(f"{pkg.__name__}.sim.sensed")
    C = importlib.import_module(f"{pkg.__name__}.sim.context")
    grid, goal, radius = sc.grid(), tuple(sc.goal), sc.terminal_radius()
    mask0, start0 = calls[0]
    first = E.solve(RP.plan_mask(mask0, grid, start0, goal, radius), grid, start0, goal, terminal_radius=radius)
    rp = RP.Replanner(first, mask=mask0)
    for mask, start in calls[1:]:
        timers.active = True
        w, c = time.perf_counter(), time.process_time()
        r = rp.resolve(mask, start, defer_remedy=True)
        timers.add("resolve", time.perf_counter() - w, time.process_time() - c)
        w, c = time.perf_counter(), time.process_time()
        if r.deferred is not None:
            S.DeferredGuidance(r.deferred, lambda: None)
        elif r.field is not None:
            C.GridGuidance(r.field)
        timers.add("sampler", time.perf_counter() - w, time.process_time() - c)
        w, c = time.perf_counter(), time.process_time()
        if r.field is not None:
            _ = r.field.equilibrium
        timers.add("rest point", time.perf_counter() - w, time.process_time() - c)
        timers.active = False
        yield r


def same(a: Any, b: Any) -> bool:
    if (a.field is None) != (b.field is None) or (a.deferred is None) != (b.deferred is None):
        return False
    if a.field is None:
        return True
    fa, fb = a.field, b.field
    ok = all(np.array_equal(getattr(fa, k), getattr(fb, k), equal_nan=True)
             for k in ("potential", "faces", "descent", "free", "start_cells", "goal_cells"))
    ok = ok and repr(fa.stats) == repr(fb.stats) and fa.equilibrium == fb.equilibrium
    return ok and (a.deferred is None or np.array_equal(a.deferred.touched, b.deferred.touched))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", default="e092c1c", help="the baseline revision (default: main before this work)")
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--duration", type=float, default=60.0)
    args = ap.parse_args(argv)
    print("machine:", machine())
    import hpfviz
    from hpfviz.field import replan as RP
    from hpfviz.field.engine import warm_up
    from hpfviz.sim import simulate

    tmp = tempfile.TemporaryDirectory()
    base = base_package(args.base, Path(tmp.name))
    importlib.import_module(f"{base.__name__}.field.engine").warm_up()  # compiles its kernels: its own cache
    warm_up()
    simulate(room(64), "nadf", {"scaling": "unit"}, duration=5.0, engine="python")
    sc = room(args.n)
    calls: list[tuple[np.ndarray, tuple[float, float]]] = []
    resolve = RP.Replanner.resolve

    def record(self: Any, blocked: Any, start: Any, defer_remedy: bool = False) -> Any:
        calls.append((np.array(blocked, dtype=bool), (float(start[0]), float(start[1]))))
        return resolve(self, blocked, start, defer_remedy)

    RP.Replanner.resolve = record  # type: ignore[method-assign]
    r = simulate(sc, "nadf", {"scaling": "unit"}, duration=args.duration, engine="python")
    RP.Replanner.resolve = resolve  # type: ignore[method-assign]
    from hpfviz.sensing import OCCUPIED
    from hpfviz.sensing import replay as replay_belief

    first_mask = replay_belief(r.history.belief_shape, r.history.diffs, until=0.0) == OCCUPIED  # the first field's
    calls.insert(0, (first_mask, (float(sc.start[0]), float(sc.start[1]))))
    print(f"this checkout: {Path(hpfviz.__file__).parent}; base: {Path(base.__file__).parent}")
    print(f"{args.n}^2 sensed run: {r.status} at {r.metrics['duration_s']:.2f} s, {len(calls) - 1} re-plans, "
          f"path {r.metrics['path_length_m']!r} m")

    tb, tn = instrument(base), instrument(hpfviz)
    for pkg, t in ((base, tb), (hpfviz, tn)):  # the kernels a re-plan compiles on first use, unmeasured
        for _ in replay(pkg, t, sc, calls[:8]):
            pass
        t.wall.clear()
        t.cpu.clear()
    gb, gn = replay(base, tb, sc, calls), replay(hpfviz, tn, sc, calls)
    identical = 0
    for _ in range(len(calls) - 1):
        identical += same(next(gb), next(gn))
    n = len(calls) - 1
    print(f"replayed side by side, base {args.base} vs this checkout: {identical} of {n} re-plans the same bit for bit")

    def table(t: Timers, title: str) -> float:
        print(f"  {title}: per re-plan [ms]   mean wall   median wall   mean cpu")
        for k in t.wall:
            w, c = np.asarray(t.wall[k]), np.asarray(t.cpu[k])
            print(f"    {k:22} {1e3 * w.sum() / n:9.3f}   {1e3 * np.median(w):9.3f}   {1e3 * c.sum() / n:9.3f}")
        return outside(t)

    def outside(t: Timers, clock: str = "wall") -> float:
        d = getattr(t, clock)
        return 1e3 * (sum(d["resolve"]) - sum(d["solve_gmg_problem"]) + sum(d["sampler"]) + sum(d["rest point"])) / n

    table(tb, f"base {args.base}")
    table(tn, "this checkout")
    ob, on = outside(tb), outside(tn)
    cb, cn = outside(tb, "cpu"), outside(tn, "cpu")
    print(f"outside the solve per re-plan: base {ob:.3f} ms -> {on:.3f} ms wall ({on / ob:.2f}x), "
          f"cpu {cb:.3f} -> {cn:.3f} ms ({cn / cb:.2f}x); target <= ~1 ms")
    gbm = 1e3 * sum(tb.wall["solve_gmg_problem"]) / n
    gnm = 1e3 * sum(tn.wall["solve_gmg_problem"]) / n
    print(f"  (solve_gmg_problem per re-plan, same run: base {gbm:.3f} ms, this checkout {gnm:.3f} ms)")
    return 0 if identical == n else 1


if __name__ == "__main__":
    sys.exit(main())
