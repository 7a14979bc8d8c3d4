"""Load on the live lab: N browser-less clients plus a steady API request rate, on loopback.

    python tests/bench/bench_load.py [--clients 20] [--rate 100] [--seconds 20]

Starts a real ``hpfviz serve`` subprocess.  Each client opens a session (small scenario),
connects a websocket to its session's viser server (as the iframe would) and keeps reading;
then the script issues ``--rate`` requests/s for ``--seconds`` (a mix: scenario reads, field
previews, obstacle edits that re-solve, run status, and a comparison run now and then) spread
over the clients.  Reports errors by kind, latency percentiles per request kind, the server's
memory (RSS) before/after, websocket bytes received, and -- as the baseline measured in the same
run -- the latency of ``GET /api/health`` on the idle server (the ratio shows the cost of load).
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing
import os
import platform
import random
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor

SCENARIO = {
    "name": "load",
    "world": {"width": 6.0, "height": 6.0, "resolution": 0.1},
    "obstacles": [{"kind": "rect", "x": 2.0, "y": 0.0, "w": 0.3, "h": 3.5}, {"kind": "circle", "x": 4.0, "y": 4.0, "r": 0.5}],
    "start": [0.8, 0.8],
    "goal": [5.2, 5.2],
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def cpu_s(pid: int) -> float:
    """User + system CPU time [s] of process ``pid`` (all threads)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q / 100 * len(xs)))] if xs else float("nan")


async def main_async(args) -> int:
    import httpx
    import websockets

    port = free_port()
    log = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 - never a pipe: a full pipe would block the server
    proc = subprocess.Popen([sys.executable, "-m", "hpfviz", "serve", "--port", str(port), "--scenario", "empty",  # noqa: ASYNC220
                             "--max-sessions", str(args.clients + 4)], stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    limits = httpx.Limits(max_connections=200, max_keepalive_connections=50)
    try:
        async with httpx.AsyncClient(base_url=base, timeout=60, limits=limits) as http:
            for _ in range(200):
                try:
                    if (await http.get("/api/health")).status_code == 200:
                        break
                except httpx.HTTPError:
                    await asyncio.sleep(0.2)
            # baseline: idle server
            idle = []
            for _ in range(30):
                t0 = time.perf_counter()
                await http.get("/api/health")
                idle.append(time.perf_counter() - t0)
            rss0 = rss_mb(proc.pid)

            sessions = []
            for _ in range(args.clients):
                r = await http.post("/api/sessions", json={"scenario": SCENARIO})
                r.raise_for_status()
                sessions.append(r.json())
            t_setup = time.perf_counter()
            for sinfo in sessions:  # warm-up: every session's first field solved and drawn
                (await http.post(f"/api/sessions/{sinfo['id']}/solve")).raise_for_status()
            await asyncio.sleep(2.0)  # the scenes finish drawing (streamlines run in the background)
            setup_s = time.perf_counter() - t_setup
            ws_bytes = Counter()
            stop = asyncio.Event()

            async def viewer(info):
                url = f"ws://127.0.0.1:{info['viser_port']}/"
                try:
                    async with websockets.connect(url, subprotocols=["viser-v1.1.1"], max_size=None) as ws:
                        while not stop.is_set():
                            try:
                                msg = await asyncio.wait_for(ws.recv(), 0.5)
                                ws_bytes[info["id"]] += len(msg)
                            except TimeoutError:
                                pass
                except Exception as exc:  # noqa: BLE001
                    errors[f"websocket {type(exc).__name__}"] += 1

            errors: Counter = Counter()
            lat: dict[str, list[float]] = defaultdict(list)
            viewers = [asyncio.create_task(viewer(s)) for s in sessions]
            await asyncio.sleep(1.0)
            reads = 100 - args.edits - args.runs
            mix = {"scenario": round(0.4 * reads), "field": round(0.32 * reads), "runs": round(0.28 * reads),
                   "edit": args.edits, "run": args.runs}
            ids = [x["id"] for x in sessions]
            cpu0, my0 = cpu_s(proc.pid), time.process_time()
            t_start = time.perf_counter()
            loop = asyncio.get_running_loop()
            with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
                futs = [loop.run_in_executor(pool, load_worker, base, ids, args.rate / args.workers, args.seconds, mix, k)
                        for k in range(args.workers)]
                for part in await asyncio.gather(*futs):
                    for kind, dt, err in part:
                        lat[kind].append(dt)
                        if err:
                            errors[f"{kind} {err}"] += 1
            wall = time.perf_counter() - t_start
            server_cpu, client_cpu = cpu_s(proc.pid) - cpu0, time.process_time() - my0
            rss1 = rss_mb(proc.pid)
            stop.set()
            await asyncio.gather(*viewers)
            health = (await http.get("/api/health")).json()
            for s in sessions:
                await http.delete(f"/api/sessions/{s['id']}")
            rss2 = rss_mb(proc.pid)
    finally:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()

    total = sum(len(v) for v in lat.values())
    print(f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}, load {os.getloadavg()[0]:.1f}")
    print(f"mix: {args.edits}% obstacle edits, {args.runs}% run starts, the rest reads (scenario, field preview, run status)")
    print(f"{args.clients} clients (session + viser websocket each), {total} requests in {wall:.1f} s "
          f"= {total / wall:.1f} req/s (asked {args.rate}/s)")
    print(f"setup: {args.clients} sessions solved and drawn in {setup_s:.1f} s (before the load phase)")
    print(f"baseline idle GET /api/health: p50 {statistics.median(idle) * 1e3:.1f} ms")
    print(f"{'kind':<9} {'n':>5} {'p50 ms':>8} {'p90 ms':>8} {'p99 ms':>8} {'max ms':>8} {'p50/idle':>9}")
    for kind, xs in sorted(lat.items()):
        print(f"{kind:<9} {len(xs):>5} {pct(xs, 50) * 1e3:>8.1f} {pct(xs, 90) * 1e3:>8.1f} {pct(xs, 99) * 1e3:>8.1f} "
              f"{max(xs) * 1e3:>8.1f} {pct(xs, 50) / statistics.median(idle):>9.1f}")
    print(f"CPU during the load phase: server {server_cpu:.1f} s ({1e3 * server_cpu / max(total, 1):.1f} ms/request), "
          f"viewer process {client_cpu:.1f} s, wall {wall:.1f} s on {os.cpu_count()} cores shared with other work")
    print(f"errors: {dict(errors) or 'none'}")
    print(f"websocket bytes received: total {sum(ws_bytes.values()) / 1e6:.1f} MB, "
          f"{sum(1 for s in sessions if ws_bytes[s['id']] > 0)}/{len(sessions)} viewers got scene data")
    print(f"server RSS: {rss0:.0f} MB idle -> {rss1:.0f} MB under load -> {rss2:.0f} MB after closing the sessions")
    print(f"server health at the end: {health}")
    log.seek(0)
    tracebacks = log.read().count("Traceback")
    print(f"server log: {tracebacks} tracebacks")
    hard = {k: v for k, v in errors.items() if "expected" not in k}
    return 1 if hard else 0


def load_worker(base: str, ids: list[str], rate: float, seconds: float, mix: dict, seed: int) -> list:
    """One load process: ``rate`` requests/s for ``seconds`` from a thread pool over keep-alive
    connections; returns ``[(kind, latency_s, error or None), ...]``."""
    from concurrent.futures import ThreadPoolExecutor

    import httpx

    rng = random.Random(seed)
    kinds = [k for k, w in mix.items() for _ in range(w)]
    http = httpx.Client(base_url=base, timeout=60, limits=httpx.Limits(max_connections=32))

    def one(kind, sid, x):
        t0 = time.perf_counter()
        err = None
        try:
            if kind == "scenario":
                r = http.get(f"/api/sessions/{sid}/scenario")
            elif kind == "field":
                r = http.get(f"/api/sessions/{sid}/field", params={"wait": "false", "size": 48})
            elif kind == "edit":
                r = http.put(f"/api/sessions/{sid}/obstacles/1", json={"kind": "circle", "x": x, "y": 4.0, "r": 0.5})
            elif kind == "runs":
                r = http.get(f"/api/sessions/{sid}/runs")
            else:
                r = http.post(f"/api/sessions/{sid}/runs", json={"controllers": [{"controller": "nadf"}], "duration": 20})
            if r.status_code == 429 and kind == "run":
                err = "429 (cap, expected)"
            elif r.status_code >= 400:
                err = str(r.status_code)
        except httpx.HTTPError as exc:
            err = type(exc).__name__
        return kind, time.perf_counter() - t0, err

    with ThreadPoolExecutor(24) as ex:
        futs = []
        t0 = time.perf_counter()
        for i in range(int(rate * seconds)):
            delay = t0 + i / rate - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            futs.append(ex.submit(one, rng.choice(kinds), rng.choice(ids), round(rng.uniform(3.2, 4.8), 2)))
        out = [f.result() for f in futs]
    http.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--rate", type=float, default=100.0, help="API requests per second")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--workers", type=int, default=4, help="load-generating processes")
    ap.add_argument("--edits", type=int, default=5, help="percent of requests that move an obstacle (each re-solves)")
    ap.add_argument("--runs", type=int, default=1, help="percent of requests that start a comparison run")
    return asyncio.run(main_async(ap.parse_args()))


if __name__ == "__main__":
    sys.exit(main())
