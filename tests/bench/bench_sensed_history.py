"""What a sensed lab run's stored history costs, and what the distance plot's re-plan marks cost.

Run on demand:  python tests/bench/bench_sensed_history.py [--preset sensor-office] [--reps 15]

Runs the preset's kinematic controller (unit scaling, a = 1) through the lab's engine, then:

* the history blob (``hpfviz.server.sensedhistory.encode_track``) in bytes, against the same
  content as plain compressed arrays measured in the same run (float32 tails and heads, int32
  indices and uint8 values): the baseline;
* encode and decode time (wall and CPU, medians of ``--reps``);
* ``plot_data`` of the run at its end with and without its re-plan marks, interleaved, medians,
  and their ratio.

No assertion: timing claims live here only.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def timed(fn, reps: int) -> tuple[float, float]:
    """Median wall and CPU seconds of ``fn()``."""
    wall, cpu = [], []
    for _ in range(reps):
        w, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu)


def plain_npz(track) -> int:
    """The baseline: the track's content as plain arrays, compressed."""
    arrays = {
        "diff_t": np.array([d.t for d in track.diffs]),
        "diff_i": np.concatenate([d.indices for d in track.diffs]).astype(np.int32) if track.diffs else np.zeros(0),
        "diff_v": np.concatenate([d.values for d in track.diffs]) if track.diffs else np.zeros(0),
        "tails": np.concatenate([f.tails for f in track.frames]).astype(np.float32),
        "heads": np.concatenate([f.heads for f in track.frames]).astype(np.float32),
        "replans": np.array(track.replan_times), "ms": np.array(track.resolve_ms),
    }
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return len(buf.getvalue())


def main() -> None:
    import viser

    from hpfviz.scenario import Scenario
    from hpfviz.server import engine
    from hpfviz.server.scene import LabScene
    from hpfviz.server.scene.plots import plot_data
    from hpfviz.server.sensedhistory import decode_track, encode_track

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="sensor-office")
    ap.add_argument("--reps", type=int, default=15)
    a = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    sc = Scenario.model_validate(json.loads((ROOT / f"hpfviz/scenario/presets/{a.preset}.json").read_text()))
    field = engine.solve(sc)
    chunks: list = []
    res = engine.run_streaming(sc, field, "kinematic", {"scaling": "unit", "a": 1.0}, duration=300, dt=None,
                               max_samples=20_000, chunk_s=None, on_chunk=lambda *c: chunks.append(c))
    track = chunks[0][3]["sensing"]
    print(f"{a.preset} kinematic: {res.status} at {res.t[-1]:.1f} s, {len(track.replan_times)} re-plans, "
          f"{len(track.diffs)} belief changes ({sum(len(d) for d in track.diffs)} cells), {len(track.frames)} "
          f"frames ({sum(len(f.tails) for f in track.frames)} arrows)")

    blob, dropped = encode_track(track)
    assert blob is not None
    base = plain_npz(track)
    print(f"history blob        : {len(blob)} bytes (frames dropped: {dropped}); plain arrays (baseline) "
          f"{base} bytes; ratio {base / len(blob):.2f}x")
    for name, fn in (("encode", lambda: encode_track(track)), ("decode", lambda: decode_track(blob))):
        w, c = timed(fn, a.reps)
        print(f"{name} wall / CPU   : {1e3 * w:.2f} / {1e3 * c:.2f} ms")

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    lab = LabScene(server, flush_hz=0)
    lab.set_field(field, sc)
    lab.begin_runs([{"id": "r1", "controller": "kinematic", "color": "#0072B2", "robot": "point"}])
    for t, x, u, extra in chunks:
        lab.push_samples("r1", t, x, u, extra)
    lab.flush()
    runs, t_end = lab.runs.in_order(), float(res.t[-1])
    marks = {"r1": list(track.replan_times)}
    plain, marked = [], []
    for _ in range(a.reps):  # interleaved A/B
        plain.append(timed(lambda: plot_data(runs, t_end, 400), 1))
        marked.append(timed(lambda: plot_data(runs, t_end, 400, marks), 1))
    pw, pc = (statistics.median(v) for v in zip(*plain, strict=True))
    mw, mc = (statistics.median(v) for v in zip(*marked, strict=True))
    print(f"plot_data at the end: without marks {1e3 * pw:.2f} / {1e3 * pc:.2f} ms (wall / CPU), with "
          f"{len(track.replan_times)} marks {1e3 * mw:.2f} / {1e3 * mc:.2f} ms; ratio {mw / pw:.2f}x wall, "
          f"{mc / max(pc, 1e-9):.2f}x CPU")
    lab.close()
    server.stop()


if __name__ == "__main__":
    main()
