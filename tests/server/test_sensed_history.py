"""A sensed or moving-world lab run's history is stored with the run: after a restart of the app
on the same database the belief route answers what it answered before; the stored blob is capped
(field frames thinned first), and a database of the previous schema opens with its runs."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest

from hpfviz.sensing import BeliefDiff
from hpfviz.server import store as store_mod
from hpfviz.server.sensedhistory import decode_track, encode_track
from hpfviz.server.sensedrun import FieldFrame, SensedTrack, belief_payload
from hpfviz.server.store import DB_NAME, Store

from .conftest import SMALL, make_client, wait_runs

MOVER = {"kind": "circle", "x": 3.0, "y": 1.0, "r": 0.2,
         "motion": {"kind": "linear", "velocity": [0.0, 0.4], "bounce": True}}
SENSED = {**SMALL, "name": "small-sensed", "obstacles": SMALL["obstacles"] + [MOVER],
          "sensor": {"kind": "lidar", "range": 0.8, "rays": 90, "rate_hz": 10, "unknown": "free"}}
KIN = {"controller": "kinematic", "params": {"scaling": "unit", "a": 1.0}}
BOX = {"kind": "rect", "x": 0.2, "y": 0.2, "w": 0.3, "h": 0.3}


def _times(sensing: dict, t_end: float) -> list[float]:
    """Times to ask at: the start, re-plan times themselves (the diffs and frames change there),
    times between them, past the end."""
    rp = sensing["replan_times"]
    picks = [rp[0], rp[len(rp) // 2], rp[-1]]
    return [0.0, *picks, *(p + 0.037 for p in picks), t_end / 3, t_end + 5.0]


def _answers(c, sid: str, rid: str, times: list[float]) -> list[dict]:
    out = []
    for t in times:
        r = c.get(f"/api/sessions/{sid}/runs/{rid}/belief", params={"t": t})
        assert r.status_code == 200, r.text
        out.append(r.json())
    return out


def _assert_same(before: dict, after: dict) -> None:
    """Equal, but for the pose and the rays cast from it: the trajectory's states are stored as
    float32 (round-off of 1e-7 m; a point robot's heading is the direction between neighbouring
    samples, 1 cm apart, so it moves by 1e-4 rad; the rays' endpoints are answered to 1e-3 m)."""
    a, b = dict(before), dict(after)
    pa, pb = a.pop("pose"), b.pop("pose")
    ra, rb = a.pop("rays"), b.pop("rays")
    assert a == b
    assert pb[:2] == pytest.approx(pa[:2], abs=1e-6) and pb[2] == pytest.approx(pa[2], abs=1e-3)
    assert (ra is None) == (rb is None)
    if ra is not None:
        assert rb["origin"] == pytest.approx(ra["origin"], abs=1e-6) and rb["hit"] == ra["hit"]
        assert np.allclose(rb["endpoints"], ra["endpoints"], atol=1.01e-3)


@pytest.mark.slow
def test_after_a_restart_the_belief_route_answers_as_before(tmp_path):
    with make_client(data_dir=tmp_path) as c:
        sid = c.post("/api/sessions", json={"scenario": SENSED}).json()["id"]
        body = {"controllers": [KIN], "duration": 30, "speed": 1000}
        assert c.post(f"/api/sessions/{sid}/runs", json=body).status_code == 202
        (run,) = wait_runs(c, sid, timeout=120)
        assert run["status"] == "reached" and run["metrics"]["replans"] >= 3
        # a later edit: the run's rays are still cast in the world it ran in
        assert c.post(f"/api/sessions/{sid}/obstacles", json=BOX).status_code == 201
        times = _times(run["sensing"], run["t"])
        before = _answers(c, sid, run["id"], times)
        last_before = c.get(f"/api/sessions/{sid}/runs/{run['id']}/belief").json()
    assert before[-1]["discovered_cells"] > before[0]["discovered_cells"]
    assert before[3]["field"]["index"] == run["metrics"]["replans"] and any(b["movers"] != [[0, 0]] for b in before)
    with make_client(data_dir=tmp_path) as c:
        (again,) = c.get(f"/api/sessions/{sid}/runs").json()["runs"]
        assert again["sensing"] == run["sensing"] and again["metrics"] == run["metrics"]
        after = _answers(c, sid, run["id"], times)
        last_after = c.get(f"/api/sessions/{sid}/runs/{run['id']}/belief").json()
    for t, b, a in zip(times, before, after, strict=True):
        assert b["t"] == t
        _assert_same(b, a)
    _assert_same(last_before, last_after)


def _track(rng, frames: int, diffs: int, shape=(30, 40), arrows=60) -> SensedTrack:
    ny, nx = shape
    tr = SensedTrack(shape, 0.1)
    for k in range(diffs):
        idx = np.sort(rng.choice(ny * nx, size=int(rng.integers(1, 80)), replace=False)).astype(np.int32)
        tr.diffs.append(BeliefDiff(0.1 * k, idx, rng.integers(0, 3, len(idx)).astype(np.uint8)))
    for k in range(frames):
        tails = rng.uniform(0, 4, (arrows, 2)).astype(np.float32)
        tr.frames.append(FieldFrame(0.5 * k, tails, tails + rng.normal(size=(arrows, 2)).astype(np.float32), 3))
    tr.replan_times = [0.5 * k for k in range(1, frames)]
    tr.resolve_ms = list(rng.uniform(1, 50, frames - 1))
    return tr


def test_a_stored_history_answers_as_the_track_it_came_from():
    rng = np.random.default_rng(7)
    tr = _track(rng, frames=12, diffs=40)
    blob, dropped = encode_track(tr)
    back = decode_track(blob)
    assert dropped == 0 and back.summary() == tr.summary()
    for t in (0.0, 0.1, 0.35, 1.0, 2.5, 3.9, 5.5, 100.0):
        assert belief_payload(back, t, None) == belief_payload(tr, t, None), t
    assert len(back.frames) == 12 and all(f.tails.dtype == np.float32 for f in back.frames)
    empty = SensedTrack(None, 0.2)  # a moving world with full knowledge: no belief, one frame
    empty.frames.append(tr.frames[0])
    got = decode_track(encode_track(empty)[0])
    assert got.shape is None and got.diffs == [] and got.summary() == empty.summary()
    assert belief_payload(got, 1.0, None) == belief_payload(empty, 1.0, None)


def test_the_stored_history_is_capped_frames_first():
    rng = np.random.default_rng(8)
    tr = _track(rng, frames=64, diffs=30)
    full, _ = encode_track(tr)
    blob, dropped = encode_track(tr, cap=len(full) // 3)
    assert blob is not None and len(blob) <= len(full) // 3 and 0 < dropped < 64
    back = decode_track(blob)
    assert len(back.frames) == 64 - dropped and back.frames[-1].t == tr.frames[-1].t  # the newest stays
    assert [d.t for d in back.diffs] == [d.t for d in tr.diffs]  # the belief is whole
    for t in (0.0, 1.55, 100.0):
        assert np.array_equal(back.belief_at(t), tr.belief_at(t))
    assert encode_track(tr, cap=200) == (None, 64)  # not even the belief fits: nothing is kept


def test_a_version_4_file_opens_and_keeps_histories_from_then_on(tmp_path):
    path = tmp_path / DB_NAME
    db = sqlite3.connect(path)
    for step in store_mod.MIGRATIONS[:4]:
        step(db)
    db.execute("PRAGMA user_version = 4")
    db.execute("INSERT INTO sessions (id, view_id, created, last_edit, last_active) VALUES ('s1', 'v1', 1, 2, 3)")
    db.execute("INSERT INTO revisions VALUES ('s1', 0, ?, 1.0)", (json.dumps(SMALL),))
    info = {"controller": "kinematic", "params": {}, "status": "reached", "metrics": {}, "revision": 0}
    db.execute("INSERT INTO runs (session_id, run_id, seq, status, info, request, created, revision) "
               "VALUES ('s1', 'r1', 1, 'reached', ?, '{}', 1.0, 0)", (json.dumps(info),))
    db.commit()
    db.close()
    st = Store(path)
    assert st.version == store_mod.SCHEMA_VERSION == 5
    (old,) = st.load("s1").runs
    assert (old.run_id, old.history) == ("r1", None)
    size = st.sizes()["s1"]
    st.add_runs("s1", [("r2", 2, {**info, "status": "queued"})], {})
    blob = b"\x01" * 1000
    st.finish_run("s1", "r2", info, None, blob)
    assert [r.history for r in st.load("s1").runs] == [None, blob]
    assert st.sizes()["s1"] >= size + 1000  # a history counts towards the session's size
    st.close()


def test_a_stored_run_without_history_answers_409(tmp_path):
    with make_client(data_dir=tmp_path) as c:
        sid = c.post("/api/sessions", json={"scenario": SENSED}).json()["id"]
        body = {"controllers": [KIN], "duration": 2, "speed": 1000}
        assert c.post(f"/api/sessions/{sid}/runs", json=body).status_code == 202
        (run,) = wait_runs(c, sid, timeout=120)
        assert c.get(f"/api/sessions/{sid}/runs/{run['id']}/belief").status_code == 200
    db = sqlite3.connect(tmp_path / DB_NAME)  # as an older hpfviz left it
    db.execute("UPDATE runs SET history = NULL")
    db.commit()
    db.close()
    with make_client(data_dir=tmp_path) as c:
        r = c.get(f"/api/sessions/{sid}/runs/{run['id']}/belief")
        assert r.status_code == 409 and "without its history" in r.json()["detail"]
