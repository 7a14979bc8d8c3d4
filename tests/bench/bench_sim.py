"""Batch simulation throughput (issue 3 target: >= 1e7 robot-steps/s for nadf on a 512^2 field).

Run on demand:  python tests/bench/bench_sim.py [--robots 4000] [--steps 2000]

Measures, in the same run and on the same field and starts:
  1. the compiled batch kernel (hpfviz.simulate_batch, engine numba, parallel over robots);
  2. the vectorised numpy batch (engine numpy), the baseline of NOTES 1b;
  3. per-robot scipy solve_ivp (RK45, rtol 1e-6) for a few robots, counted in dt-steps of
     simulated time so the rates compare like for like;
and prints robot-steps/s and the ratios.  No assertion: timing claims live here only.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np


def build(n: int = 512):
    from hpfviz.scenario import Scenario

    L = n * 0.05
    obstacles = [
        {"kind": "rect", "x": 0.3 * L, "y": 0.0, "w": 0.02 * L, "h": 0.65 * L},
        {"kind": "rect", "x": 0.65 * L, "y": 0.35 * L, "w": 0.02 * L, "h": 0.65 * L},
        {"kind": "circle", "x": 0.15 * L, "y": 0.75 * L, "r": 0.06 * L},
        {"kind": "rect", "x": 0.45 * L, "y": 0.2 * L, "w": 0.08 * L, "h": 0.08 * L},
        {"kind": "polygon", "points": [[0.8 * L, 0.1 * L], [0.9 * L, 0.1 * L], [0.85 * L, 0.25 * L]]},
    ]
    return Scenario.model_validate({
        "name": "bench-512", "world": {"width": L, "height": L, "resolution": 0.05}, "obstacles": obstacles,
        "start": [0.1 * L, 0.1 * L], "goal": [0.9 * L, 0.9 * L],
    })


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", type=int, default=4000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--numpy-robots", type=int, default=1000)
    ap.add_argument("--numpy-steps", type=int, default=200)
    ap.add_argument("--ivp-robots", type=int, default=3)
    args = ap.parse_args()

    from hpfviz.field import solve_field
    from hpfviz.sim import free_cell_starts, simulate_batch
    from hpfviz.sim.core import Context

    print(f"machine: {platform.machine()} {platform.processor() or ''} cpus={os.cpu_count()} "
          f"python {platform.python_version()}, load average {os.getloadavg()[0]:.1f} "
          "(rates per CPU-second are printed too: they suffer less from other processes)")
    sc = build()
    t = time.perf_counter()
    field = solve_field(sc)
    print(f"field {field.grid.nx}x{field.grid.ny} solved in {time.perf_counter() - t:.2f} s")
    rng = np.random.default_rng(0)
    free = free_cell_starts(field)
    starts = free[rng.choice(len(free), args.robots, replace=False)]
    dt = 0.01
    # warm-up (numba load / compile), not timed
    simulate_batch(sc, starts[:8], "nadf", field=field, dt=dt, duration=10 * dt)

    dur = args.steps * dt
    c0 = time.process_time()
    b = simulate_batch(sc, starts, "nadf", {"Bd": 2.5}, field=field, dt=dt, duration=dur, engine="numba")
    nb_cpu = b.robot_steps / (time.process_time() - c0)
    nb_rate = b.robot_steps_per_s
    print(f"numba batch : {args.robots} robots x <= {args.steps} steps: {b.robot_steps:.3e} robot-steps "
          f"in {b.wall_s:.2f} s = {nb_rate:.3e} robot-steps/s wall  (target 1e7), {nb_cpu:.3e} per CPU-s")

    m = min(args.numpy_robots, args.robots)
    c0 = time.process_time()
    bn = simulate_batch(sc, starts[:m], "nadf", {"Bd": 2.5}, field=field, dt=dt, duration=args.numpy_steps * dt,
                        engine="numpy")
    np_cpu = bn.robot_steps / (time.process_time() - c0)
    np_rate = bn.robot_steps_per_s
    print(f"numpy batch : {m} robots x <= {args.numpy_steps} steps: {np_rate:.3e} robot-steps/s wall, "
          f"{np_cpu:.3e} per CPU-s")

    from scipy.integrate import solve_ivp

    ctx = Context(sc, "nadf", {"Bd": 2.5}, field, duration=dur, dt=dt)
    ivp_steps, ivp_wall = 0, 0.0
    for s in starts[: args.ivp_robots]:
        x0 = np.array([s[0], s[1], 0.0, 0.0])
        t = time.perf_counter()
        sol = solve_ivp(lambda tt, y: ctx.deriv(tt, y[None, :])[0][0], (0.0, 20.0), x0, rtol=1e-6, atol=1e-9)
        ivp_wall += time.perf_counter() - t
        ivp_steps += round(sol.t[-1] / dt)
    ivp_rate = ivp_steps / ivp_wall
    print(f"solve_ivp   : {args.ivp_robots} robots one by one, 20 s each: {ivp_rate:.3e} dt-steps/s")
    print(f"ratios      : numba/numpy = {nb_rate / np_rate:.1f}x, numba/solve_ivp = {nb_rate / ivp_rate:.0f}x, "
          f"numpy/solve_ivp = {np_rate / ivp_rate:.0f}x")
    print(f"outcome     : reached {b.success_rate()[0]:.1%}, collided {b.collided.mean():.1%} of {args.robots} starts")


if __name__ == "__main__":
    main()
