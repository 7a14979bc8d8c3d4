"""Field engine benchmark (on demand, not collected by pytest):

    python tests/bench/bench_field.py [--sizes 256 512 1024] [--solvers gmg amg direct sor] [--sor-cap 400]

Neumann solve time (eq. 1, tol 1e-10, flatness remedy off so only the solve is timed) on a
cluttered room (the reference room of docs/reference-room.md at n x n cells) and on the fishbone maze preset
(40-width dead ends) at about n x n cells, for each solver, with the ratio to red-black SOR with
Young's optimal omega measured in the same run.  Above 256², SOR is run for ``--sor-cap`` sweeps
only and its time is *extrapolated*: (measured time per sweep) x (sweeps it needs), where the
sweeps it needs are the count measured to convergence at 256² scaled linearly with n (optimal
SOR needs O(n) sweeps); the printout says so.  The time to estimate omega is reported apart and
not charged to SOR.  Also: warm re-solve after one obstacle moves (256²), goal drag without
refactorisation (direct), and the flatness-remedy cost on the maze.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np


def machine() -> str:
    import numpy
    import scipy
    from threadpoolctl import threadpool_info

    blas = ", ".join(f"{i.get('internal_api')} {i.get('version')} ({i.get('num_threads')} thr)"
                     for i in threadpool_info() if i.get("user_api") == "blas") or "unknown"
    try:
        one, five, fifteen = os.getloadavg()
        load = f"load avg {one:.1f} {five:.1f} {fifteen:.1f}"
    except OSError:
        load = ""
    return (f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}, numpy {numpy.__version__}, "
            f"scipy {scipy.__version__}, BLAS {blas}; {load}")


def scenario(kind: str, n: int):
    from hpfviz import limits
    from hpfviz.scenario import load_scenario, parse_scenario

    limits.MAX_CELLS = max(limits.MAX_CELLS, n * n)  # 2048^2 is above the default cap of 4M cells
    base = load_scenario("paper-room" if kind == "cluttered" else "maze")
    d = json.loads(base.model_dump_json())
    d["world"]["resolution"] = max(d["world"]["width"], d["world"]["height"]) / n
    return parse_scenario(json.dumps(d))


def timed(fn, *a, **kw):
    t0 = time.perf_counter()
    out = fn(*a, **kw)
    return out, time.perf_counter() - t0


def sor_run(sc, cap, tol=1e-10):
    """(seconds, sweeps, converged, omega_s, residual) of red-black SOR, at most ``cap`` sweeps."""
    from hpfviz.field import build_problem
    from hpfviz.field.solvers import jacobi_radius, solve_sor, young_omega

    prob, _, _ = build_problem(sc.occupancy(), sc.grid(), sc.start, sc.goal, bc=sc.field.bc)
    A, b, idx = prob.system()
    t0 = time.perf_counter()
    omega = young_omega(jacobi_radius(A, A.diagonal()))
    t_omega = time.perf_counter() - t0
    (x, extra), t = timed(solve_sor, A, b, None, tol, idx=idx, omega=omega, maxiter=cap or 10**7)
    res = float(np.linalg.norm(b - A @ x) / np.linalg.norm(b))
    return t, extra["iterations"], res <= tol, t_omega, res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[256, 512, 1024])
    ap.add_argument("--solvers", nargs="+", default=["gmg", "amg", "direct", "sor"])
    ap.add_argument("--layouts", nargs="+", default=["cluttered", "maze"])
    ap.add_argument("--sor-cap", type=int, default=400, help="SOR sweeps above 256^2 (then extrapolated)")
    args = ap.parse_args(argv)

    from hpfviz.field import solve, solve_field
    from hpfviz.field.engine import warm_up

    print("machine:", machine())
    print("warming up the compiled kernels ...", flush=True)
    warm_up()  # every compiled kernel, the deeper hierarchies' too (numba's cache loads them on first use)
    for kind in ("cluttered", "maze"):
        solve_field(scenario(kind, 256), method="gmg")
    print(f"{'layout':10} {'n':>5} {'solver':7} {'time [s]':>10} {'iters':>7} {'residual':>9} {'SOR/this':>9}  note")
    sor_sweeps_256: dict[str, int] = {}
    for kind in args.layouts:
        for n in sorted(args.sizes):
            sc = scenario(kind, n)
            rows = []
            sor_time = None
            if "sor" in args.solvers:
                cap = None if n <= 256 else args.sor_cap
                t, sweeps, conv, t_om, res = sor_run(sc, cap)
                note = f"omega estimate {t_om:.2f} s not included"
                if conv:
                    sor_time = t
                    sor_sweeps_256.setdefault(kind, sweeps) if n == 256 else None
                else:
                    need = sor_sweeps_256.get(kind)
                    if need is None:
                        note += "; not converged and no 256^2 count to extrapolate from"
                    else:
                        need = int(round(need * n / 256))
                        sor_time = t / sweeps * need
                        note = (f"EXTRAPOLATED: {sweeps} sweeps took {t:.1f} s, x {need} sweeps needed "
                                f"(256^2 count x n/256); " + note)
                rows.append(("sor", sor_time if sor_time else t, sweeps if conv else f"{sweeps}*", res, note))
            for m in args.solvers:
                if m == "sor":
                    continue
                f, t = timed(solve_field, sc, method=m, flatness="none")
                rows.append((m, t, f.info.iterations, f.info.residual, f"setup {f.info.setup_s:.2f} s"))
            for m, t, it, res, note in rows:
                ratio = f"{sor_time / t:9.1f}" if sor_time else f"{'-':>9}"
                print(f"{kind:10} {n:>5} {m:7} {t:10.3f} {it!s:>7} {res:9.1e} {ratio}  {note}", flush=True)

    # -- interactive edits at 256^2 --------------------------------------------------------
    print("\ninteractive edits at 256^2 (cluttered room):")
    sc = scenario("cluttered", 256)
    blocked, grid = sc.occupancy(), sc.grid()
    for m in ("gmg", "amg"):
        first = solve(blocked, grid, sc.start, sc.goal, method=m, flatness="none")
        moved = blocked.copy()
        box = sc.obstacles[3]  # the box at x in [4.2, 5.0]: move it one cell to the right
        h = grid.resolution
        j0, j1 = int(box.y / h), int((box.y + box.h) / h)
        i0, i1 = int(box.x / h), int((box.x + box.w) / h)
        moved[j0:j1, i0:i1] = False
        moved[j0:j1, i0 + 1 : i1 + 1] = True
        cold, tc = timed(solve, moved, grid, sc.start, sc.goal, method=m, flatness="none")
        warm, tw = timed(solve, moved, grid, sc.start, sc.goal, method=m, flatness="none", warm=first)
        print(f"  obstacle moved, {m}: cold {tc * 1e3:.0f} ms ({cold.info.iterations} it), warm {tw * 1e3:.0f} ms "
              f"({warm.info.iterations} it), max |dV| {np.nanmax(np.abs(warm.potential - cold.potential)):.1e}")
    for n in (256, 1024):
        if n not in args.sizes and n != 256:
            continue
        sc = scenario("cluttered", n)
        blocked, grid = sc.occupancy(), sc.grid()
        first, t1 = timed(solve, blocked, grid, sc.start, sc.goal, method="direct", flatness="none")
        drag, t2 = timed(solve, blocked, grid, sc.start, (5.5, 8.0), method="direct", flatness="none", warm=first)
        fresh, t3 = timed(solve, blocked, grid, sc.start, (5.5, 8.0), method="direct", flatness="none")
        print(f"  goal drag {n}^2, direct: first solve {t1:.2f} s (factor {first.info.setup_s:.2f} s), drag "
              f"{t2 * 1e3:.0f} ms (reused factor: {drag.info.reused_factor}), fresh {t3:.2f} s -> {t3 / t2:.0f}x")

    print("\nflatness remedy (maze preset, 168x178):")
    mz = scenario("maze", 178)
    for bc in ("neumann", "dirichlet"):
        raw, t0 = timed(solve_field, mz, method="gmg", bc=bc, flatness="none")
        rem, t1 = timed(solve_field, mz, method="gmg", bc=bc)
        xs, ys = rem.grid.centers()
        iy, ix = np.nonzero(rem.free & ~rem.goal_cells)
        pts = np.stack([xs[ix], ys[iy]], axis=1)
        ok_rem = rem.trace_many(pts).reached.mean()
        ok_raw = raw.trace_many(pts, max_length=60.0).reached.mean()
        print(f"  {bc}: raw flat cells {raw.stats.flat_cells}/{raw.stats.free_cells}, traces reaching the goal "
              f"raw {ok_raw:.1%} -> remedied {ok_rem:.1%}; remedy {rem.stats.remedy_levels} levels, "
              f"+{t1 - t0:.2f} s, min |descent| {rem.stats.min_descent:.1e} /m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
