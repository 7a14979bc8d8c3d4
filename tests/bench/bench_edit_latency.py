"""Edit latency of the live lab: an obstacle move -> new guidance arrows in the viser scene.

    python tests/bench/bench_edit_latency.py [--n 256] [--moves 12]

Runs the real app in-process (TestClient, real per-session ViserServer and LabScene).  For each
move it PUTs the obstacle and times until ``LabScene.set_field`` has returned for that revision
(the arrows node holds the new field).  Baseline measured in the same run: a cold
``solve_field`` of the same layout (no warm start).  Target (issue 5): <= 150 ms at 256^2.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import threading
import time


def scenario(n: int) -> dict:
    h = 0.05
    L = n * h
    return {
        "name": f"bench-{n}",
        "world": {"width": L, "height": L, "resolution": h},
        "obstacles": [
            {"kind": "rect", "x": 0.30 * L, "y": 0.0, "w": 0.02 * L, "h": 0.65 * L},
            {"kind": "rect", "x": 0.65 * L, "y": 0.35 * L, "w": 0.02 * L, "h": 0.65 * L},
            {"kind": "circle", "x": 0.48 * L, "y": 0.50 * L, "r": 0.06 * L},
            {"kind": "rect", "x": 0.45 * L, "y": 0.15 * L, "w": 0.08 * L, "h": 0.08 * L},
        ],
        "start": [0.12 * L, 0.12 * L],
        "goal": [0.88 * L, 0.88 * L],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("--n", type=int, default=256, help="grid side (cells), cell 0.05 m")
    ap.add_argument("--moves", type=int, default=12)
    ap.add_argument("--method", default=None, help="field solver of the session (default: the engine's)")
    args = ap.parse_args()

    import numpy as np
    from fastapi.testclient import TestClient
    from threadpoolctl import threadpool_info

    from hpfviz.field import solve_field
    from hpfviz.scenario import Scenario
    from hpfviz.server.app import create_app
    from hpfviz.server.scene import LabScene
    from hpfviz.server.settings import ServerSettings

    done: dict[int, float] = {}
    drawn: dict[int, float] = {}
    cond = threading.Condition()
    scenes = []

    class TimedScene(LabScene):
        def set_field(self, field, scenario):
            t0 = time.perf_counter()
            super().set_field(field, scenario)
            with cond:
                done[id(field)] = time.perf_counter()
                drawn[id(field)] = done[id(field)] - t0
                cond.notify_all()

    def factory(server):
        s = TimedScene(server)
        scenes.append(s)
        return s

    sc = scenario(args.n)
    print(f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}, numpy {np.__version__}, "
          f"BLAS {[i.get('internal_api') for i in threadpool_info()]}, load {os.getloadavg()[0]:.1f}")
    settings = ServerSettings(solve_method=args.method)
    print(f"grid {args.n}x{args.n}, solver {args.method or 'engine default'}, debounce {settings.debounce_s * 1e3:.0f} ms, max_arrows {settings.max_arrows}")

    with TestClient(create_app(settings, scene_factory=factory)) as c:
        sid = c.post("/api/sessions", json={"scenario": sc}).json()["id"]
        first = c.post(f"/api/sessions/{sid}/solve").json()
        session = c.app.state.manager.get(sid)

        # baseline: a cold solve of the same layout, in the same process and BLAS setting
        cold = []
        model = Scenario.model_validate(sc)
        for _ in range(3):
            t0 = time.perf_counter()
            solve_field(model, **({"method": args.method} if args.method else {}))
            cold.append(time.perf_counter() - t0)
        cold_s = min(cold)

        lat, solve_s, draw_s = [], [], []
        box = dict(sc["obstacles"][3])
        for k in range(args.moves):
            box["x"] = round(sc["obstacles"][3]["x"] + 0.05 * (k % 4 + 1), 4)
            t0 = time.perf_counter()
            r = c.put(f"/api/sessions/{sid}/obstacles/3", json=box)
            assert r.status_code == 200, r.text
            rev = r.json()["revision"]
            with cond:
                while True:
                    with session.lock:
                        f = session.field if session.field_revision == rev else None
                    if f is not None and id(f) in done:
                        break
                    cond.wait(0.5)
            t1 = done[id(f)]
            lat.append(t1 - t0)
            solve_s.append(f.info.solve_s)
            draw_s.append(drawn[id(f)])
        print(f"first (cold) solve in the app: {first['field']['solve_s'] * 1e3:.0f} ms ({first['field']['solver']})")
        print(f"cold solve_field baseline     : {cold_s * 1e3:.1f} ms (best of 3)")
        med = statistics.median(lat)
        print(f"obstacle move -> new arrows   : median {med * 1e3:.1f} ms, min {min(lat) * 1e3:.1f}, "
              f"max {max(lat) * 1e3:.1f} ms over {len(lat)} moves")
        print(f"  of which warm solve         : median {statistics.median(solve_s) * 1e3:.1f} ms "
              f"(warm_started={f.info.warm_started})")
        print(f"  of which scene.set_field    : median {statistics.median(draw_s) * 1e3:.1f} ms "
              "(heat map, arrows, surface; the rest is HTTP, validation, check_layout)")
        print(f"ratio edit latency / cold solve: {med / cold_s:.2f}")
        print(f"target 150 ms: {'met' if med <= 0.150 else 'NOT met'}")


if __name__ == "__main__":
    main()
