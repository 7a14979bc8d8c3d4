"""Durable sessions: the SQLite store (schema migration, expiry by age and by size), a restart
of the app on the same data folder (ids, tokens, revisions, runs come back), ``If-Match`` and
atomic parallel adds with persistence, the teacher's token boundary."""

from __future__ import annotations

import json
import sqlite3
import threading

import pytest

from hpfviz.server import store as store_mod
from hpfviz.server.store import DB_NAME, Store

from .conftest import SMALL, make_client, wait_runs

BOX = {"kind": "rect", "x": 0.2, "y": 3.0, "w": 0.3, "h": 0.3}


def test_a_version_1_file_is_migrated(tmp_path):
    path = tmp_path / DB_NAME
    db = sqlite3.connect(path)
    store_mod.MIGRATIONS[0](db)
    db.execute("PRAGMA user_version = 1")
    db.execute("INSERT INTO sessions VALUES ('s1', 'v1', 10.0, 20.0)")
    db.execute("INSERT INTO revisions VALUES ('s1', 0, ?, 10.0)", (json.dumps(SMALL),))
    db.commit()
    db.close()
    st = Store(path)
    assert st.version == store_mod.SCHEMA_VERSION == 5
    got = st.load("s1")
    assert (got.view_id, got.revision, got.student_name, got.last_active, got.maps) == ("v1", 0, None, 20.0, None)
    assert st.find("v1") == ("s1", True) and st.find("s1") == ("s1", False)
    st.set_meta("k", "v")
    assert st.get_meta("k") == "v"
    st.close()
    assert Store(path).version == 5  # opening again migrates nothing


def test_a_version_3_file_keeps_its_runs_with_an_unknown_revision(tmp_path):
    path = tmp_path / DB_NAME
    db = sqlite3.connect(path)
    for step in store_mod.MIGRATIONS[:3]:
        step(db)
    db.execute("PRAGMA user_version = 3")
    db.execute("INSERT INTO sessions (id, view_id, created, last_edit, last_active) VALUES ('s1', 'v1', 1, 2, 3)")
    db.execute("INSERT INTO revisions VALUES ('s1', 0, ?, 1.0)", (json.dumps(SMALL),))
    info = {"controller": "kinematic", "params": {}, "status": "reached", "metrics": {"reached": True}}
    db.execute("INSERT INTO runs (session_id, run_id, seq, status, info, request, created) "
               "VALUES ('s1', 'r1', 1, 'reached', ?, '{}', 1.0)", (json.dumps(info),))
    db.commit()
    db.close()
    st = Store(path)
    assert st.version == 5
    (run,) = st.load("s1").runs
    assert (run.run_id, run.status, run.revision) == ("r1", "reached", None)
    assert st.summaries()[0]["runs"][0]["revision"] is None
    st.add_runs("s1", [("r2", 2, {**info, "status": "queued", "revision": 0})], {})
    assert [r.revision for r in st.load("s1").runs] == [None, 0]
    st.close()


def test_a_newer_file_is_refused(tmp_path):
    path = tmp_path / DB_NAME
    sqlite3.connect(path).execute("PRAGMA user_version = 99")
    with pytest.raises(RuntimeError, match="newer"):
        Store(path)


def test_expiry_by_age_and_by_budget(tmp_path):
    now = [1000.0]
    st = Store(tmp_path / DB_NAME, clock=lambda: now[0])
    for i in range(4):
        st.create_session(f"s{i}", f"v{i}", json.dumps({**SMALL, "name": "x" * 1000}))
        now[0] += 86400.0  # one a day
    # s0 was last used 4 days ago, s3 today
    assert st.expire(max_age_s=3.5 * 86400, budget_bytes=None) == ["s0"]
    assert st.expire(max_age_s=3.5 * 86400, budget_bytes=None, keep=["s1"]) == []
    sizes = st.sizes()
    assert set(sizes) == {"s1", "s2", "s3"} and all(n > 1000 for n in sizes.values())
    st.mark_active("s1")  # s1 is now the most recently used: s2 goes first
    assert st.expire(max_age_s=None, budget_bytes=sizes["s1"] + sizes["s3"] + 10) == ["s2"]
    assert st.expire(max_age_s=None, budget_bytes=1, keep=["s3"]) == ["s1"]
    assert st.session_ids() == ["s3"]


def test_manager_expiry_unloads_and_deletes(tmp_path):
    with make_client(data_dir=tmp_path, session_max_age_days=1.0) as c:
        m = c.app.state.manager
        sid = c.post("/api/sessions", json={"scenario": SMALL}).json()["id"]
        m.store.clock = lambda: 10 ** 10  # much later
        assert m.expire() == [sid]
        assert c.get(f"/api/sessions/{sid}").status_code == 404


def _session_state(c, sid):
    sc = c.get(f"/api/sessions/{sid}/scenario")
    runs = c.get(f"/api/sessions/{sid}/runs").json()["runs"]
    return {
        "info": c.get(f"/api/sessions/{sid}").json(),
        "etag": sc.headers["ETag"], "scenario": sc.json(),
        "revisions": c.get(f"/api/sessions/{sid}/revisions").json(),
        "runs": [{k: r[k] for k in ("id", "controller", "status", "metrics", "samples", "color")} for r in runs],
    }


@pytest.mark.slow
def test_a_restart_keeps_sessions_revisions_runs_and_tokens(tmp_path):
    with make_client(data_dir=tmp_path) as c:
        info = c.post("/api/sessions", json={"scenario": SMALL}).json()
        sid, view = info["id"], c.get(f"/api/sessions/{info['id']}").json()["view_path"].split("=")[1].split("&")[0]
        assert c.patch(f"/api/sessions/{sid}", json={"student_name": "Ada"}).json()["student_name"] == "Ada"
        assert c.post(f"/api/sessions/{sid}/obstacles", json=BOX).status_code == 201
        assert c.put(f"/api/sessions/{sid}/obstacles/1", json={**BOX, "x": 0.4}).status_code == 200
        body = {"controllers": [{"controller": "nadf"}, {"controller": "kinematic"}], "duration": 20}
        assert c.post(f"/api/sessions/{sid}/runs", json=body).status_code == 202
        wait_runs(c, sid)
        before = _session_state(c, sid)
        traj = c.get(f"/api/sessions/{sid}/runs/r1/trajectory").json()
    assert before["info"]["revision"] == 2 and len(before["revisions"]["revisions"]) == 3
    with make_client(data_dir=tmp_path) as c:
        assert c.app.state.manager.list() == []  # nothing live until asked for
        after = _session_state(c, sid)
        assert after == before
        again = c.get(f"/api/sessions/{sid}/runs/r1/trajectory").json()
        assert again["state_names"] == traj["state_names"] and len(again["t"]) == len(traj["t"])
        assert again["states"][-1] == pytest.approx(traj["states"][-1], rel=1e-5, abs=1e-5)
        # the view token works and is still read-only
        assert c.get(f"/api/sessions/{view}/scenario").json() == before["scenario"]
        assert c.post(f"/api/sessions/{view}/obstacles", json=BOX).status_code == 403
        # undo after the restart: the page puts back revision 1's layout
        rev1 = after["revisions"]["revisions"][1]
        r = c.put(f"/api/sessions/{sid}/scenario", json=rev1["scenario"], headers={"If-Match": after["etag"]})
        assert r.status_code == 200 and r.json()["revision"] == 3 and r.json()["scenario"]["obstacles"][1]["x"] == 0.2
        # new runs get new ids, the old ones are kept
        assert c.post(f"/api/sessions/{sid}/runs", json={"controllers": [{"controller": "nadf"}], "duration": 5}) \
            .json()["runs"][0]["id"] == "r3"


def test_runs_in_flight_come_back_cancelled(tmp_path):
    with make_client(data_dir=tmp_path) as c:
        sid = c.post("/api/sessions", json={"scenario": SMALL}).json()["id"]
        body = {"controllers": [{"controller": "nadf"}], "duration": 200, "speed": 1}
        assert c.post(f"/api/sessions/{sid}/runs", json=body).status_code == 202
        m = c.app.state.manager
        m.store.close()  # the process dies with the run going: nothing more is written
        m.store = Store(None)
    with make_client(data_dir=tmp_path) as c:
        runs = c.get(f"/api/sessions/{sid}/runs").json()["runs"]
        assert [r["status"] for r in runs] == ["cancelled"]


def test_if_match_and_parallel_adds_with_persistence(tmp_path):
    with make_client(data_dir=tmp_path) as c:
        sid = c.post("/api/sessions", json={"scenario": SMALL}).json()["id"]
        etag = c.get(f"/api/sessions/{sid}/scenario").headers["ETag"]
        assert c.post(f"/api/sessions/{sid}/obstacles", json=BOX, headers={"If-Match": etag}).status_code == 201
        stale = c.post(f"/api/sessions/{sid}/obstacles", json=BOX, headers={"If-Match": etag})
        assert stale.status_code == 409 and stale.json()["revision"] == 1
        assert len(stale.json()["scenario"]["obstacles"]) == 2

        def add(k):
            for i in range(20):
                box = {**BOX, "x": 0.1 + 0.01 * i, "y": 2.6 + 0.1 * k}
                assert c.post(f"/api/sessions/{sid}/obstacles", json=box).status_code == 201

        threads = [threading.Thread(target=add, args=(k,)) for k in range(2)]
        [t.start() for t in threads]
        [t.join() for t in threads]
        assert len(c.get(f"/api/sessions/{sid}/scenario").json()["obstacles"]) == 2 + 40
    with make_client(data_dir=tmp_path) as c:
        r = c.get(f"/api/sessions/{sid}/scenario")
        assert r.headers["ETag"] == '"41"' and len(r.json()["obstacles"]) == 42
        assert c.post(f"/api/sessions/{sid}/obstacles", json=BOX, headers={"If-Match": etag}).status_code == 409


@pytest.mark.slow
def test_teacher_token_boundary(tmp_path):
    with make_client(data_dir=tmp_path) as c:
        token = c.app.state.manager.teacher_token
        assert len(token) >= 24
        for bad in ({}, {"X-Teacher-Token": "nope"}, {"X-Teacher-Token": token[:-1]}):
            assert c.get("/api/teacher/sessions", headers=bad).status_code == 403
        t = {"X-Teacher-Token": token}
        info = c.post("/api/sessions", json={"scenario": SMALL}).json()
        sid = info["id"]
        c.patch(f"/api/sessions/{sid}", json={"student_name": "Grace"})
        c.post(f"/api/sessions/{sid}/runs", json={"controllers": [{"controller": "nadf"}], "duration": 30})
        wait_runs(c, sid)
        listing = c.get("/api/teacher/sessions", headers=t)
        assert listing.status_code == 200
        (row,) = listing.json()["sessions"]
        assert row["student_name"] == "Grace" and row["runs"] == 1 and row["state"] in ("idle", "live")
        assert sid not in listing.text  # view tokens only: the teacher opens sessions read-only
        assert c.get(f"/api/sessions/{row['view_id']}/scenario").status_code == 200
        # every answer a student can get, and the student's page, without the teacher's token
        seen = [c.get("/"), c.get("/web/app.js"), c.get("/web/session.js"), c.get("/api/health"),
                c.get("/api/presets"), c.get("/api/controllers"), c.get("/openapi.json"), listing,
                c.get(f"/api/sessions/{sid}"), c.get(f"/api/sessions/{sid}/scenario"),
                c.get(f"/api/sessions/{sid}/revisions"), c.get(f"/api/sessions/{sid}/runs"),
                c.get(f"/api/sessions/{sid}/runs/r1/trajectory"), c.get(f"/api/sessions/{sid}/field?size=8"),
                c.get(f"/api/sessions/{sid}/export/metrics"), c.get(f"/api/sessions/{sid}/export/scenario"),
                c.post("/api/sessions", json={"scenario": SMALL}), c.get("/teacher"),
                c.post("/api/teacher/layout", headers=t, json={"scenario": SMALL, "to": "new"}),
                c.get(f"/api/sessions/{sid}", headers={"X-Teacher-Token": token})]
        for r in seen:
            assert token not in r.text and all(token not in v for v in r.headers.values()), r.request.url


def test_teacher_pushes_a_layout_to_everyone_and_to_new_sessions(tmp_path):
    with make_client(data_dir=tmp_path, max_sessions=2) as c:
        t = {"X-Teacher-Token": c.app.state.manager.teacher_token}
        a = c.post("/api/sessions", json={"scenario": SMALL}).json()["id"]
        b = c.post("/api/sessions", json={"scenario": SMALL}).json()["id"]
        c.app.state.manager._unload(b)  # one live, one stored only
        pushed = {**SMALL, "name": "everyone", "obstacles": []}
        bad = c.post("/api/teacher/layout", headers=t, json={"scenario": {**pushed, "goal": [9.0, 9.0]}})
        assert bad.status_code == 422
        r = c.post("/api/teacher/layout", headers=t, json={"scenario": pushed, "to": "both"})
        assert r.status_code == 200 and r.json() == {"updated": 2, "start_layout": True}
        for sid in (a, b):
            sc = c.get(f"/api/sessions/{sid}/scenario")
            assert sc.json()["name"] == "everyone" and sc.headers["ETag"] == '"1"'
        c.delete(f"/api/sessions/{a}")
        new = c.post("/api/sessions", json={}).json()
        assert new["scenario_name"] == "everyone"
        names = [row["scenario_name"] for row in c.get("/api/teacher/sessions", headers=t).json()["sessions"]]
        assert names == ["everyone", "everyone"]
        assert c.delete("/api/teacher/layout", headers=t).json()["start_layout"] is False


def test_an_uploaded_map_survives_a_restart_and_goes_with_its_session(tmp_path):
    from .test_security import MOVINGAI

    with make_client(data_dir=tmp_path) as c:
        sid = c.post("/api/sessions", json={"scenario": SMALL}).json()["id"]
        r = c.post(f"/api/sessions/{sid}/map", files=[("files", ("ok.map", MOVINGAI))], data={"cell_size": "0.2"})
        assert r.status_code == 200, r.text
        before = c.get(f"/api/sessions/{sid}/scenario").json()
        assert before["map"]["path"] == "1/ok.map"
    files = list((tmp_path / "uploads").rglob("ok.map"))
    assert len(files) == 1  # kept at shutdown
    with make_client(data_dir=tmp_path) as c:
        after = c.get(f"/api/sessions/{sid}/scenario")
        assert after.json() == before and str(tmp_path) not in after.text
        r = c.put(f"/api/sessions/{sid}/scenario", json=before | {"goal": [3.0, 3.0]})
        assert r.status_code == 200, r.text
        r = c.post(f"/api/sessions/{sid}/map", files=[("files", ("two.map", MOVINGAI))], data={"cell_size": "0.2"})
        assert r.json()["scenario"]["map"]["path"] == "2/two.map"
        assert c.delete(f"/api/sessions/{sid}").status_code == 204
        assert not list((tmp_path / "uploads").rglob("*.map"))  # deleted with the session


def test_parallel_first_requests_bring_a_stored_session_back_once(tmp_path):
    with make_client(data_dir=tmp_path) as c:
        ids = [c.post("/api/sessions", json={"scenario": SMALL}).json()["id"] for _ in range(3)]
    with make_client(data_dir=tmp_path) as c:
        answers = []

        def ask(sid):
            answers.append(c.get(f"/api/sessions/{sid}/scenario").status_code)

        threads = [threading.Thread(target=ask, args=(sid,)) for sid in ids * 4]
        [t.start() for t in threads]
        [t.join() for t in threads]
        assert answers == [200] * 12
        assert sorted(s.id for s in c.app.state.manager.list()) == sorted(ids)
        assert len(c.scenes) == 3  # one scene each
