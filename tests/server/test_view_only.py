"""The view-only share link is enforced by the server: its token reads everything of a session
(scenario, field, runs, exports, info) and any other request with it gets 403; the owner's id
never shows through it; the owner keeps editing."""

from __future__ import annotations

import copy

from .conftest import SMALL, make_client, wait_runs

EDITS = [  # (method, path under the session, json body)
    ("PUT", "/scenario", SMALL | {"goal": [3.1, 3.5]}),
    ("PUT", "/scenario", {"not": "a scenario"}),  # read-only wins over a bad body
    ("POST", "/obstacles", {"kind": "circle", "x": 1.0, "y": 3.0, "r": 0.2}),
    ("PUT", "/obstacles/0", {"kind": "rect", "x": 1.0, "y": 0.0, "w": 0.4, "h": 2.4}),
    ("DELETE", "/obstacles/0", None),
    ("POST", "/solve", None),
    ("POST", "/runs", {"controllers": [{"controller": "kinematic"}], "duration": 5}),
    ("POST", "/runs/stop", None),
    ("POST", "/runs/pause", {"paused": True}),
    ("DELETE", "/runs", None),
    ("DELETE", "", None),
]


def test_view_token_reads_but_cannot_change_the_session():
    with make_client() as c:
        owner = c.post("/api/sessions", json={"scenario": SMALL}).json()
        sid, view_path = owner["id"], owner["view_path"]
        assert owner["read_only"] is False and owner["share_path"] == f"/?session={sid}"
        view = view_path.split("session=")[1].split("&")[0]
        assert view != sid and view_path.endswith("&mode=view")
        r = c.post(f"/api/sessions/{sid}/runs", json={"controllers": [{"controller": "kinematic"}], "duration": 5})
        assert r.status_code == 202, r.text
        wait_runs(c, sid)
        before = c.get(f"/api/sessions/{sid}/scenario").json()

        info = c.get(f"/api/sessions/{view}")
        assert info.status_code == 200 and info.json()["read_only"] is True and info.json()["id"] == view
        assert sid not in info.text  # the view link never reveals the edit link
        for path in ("/scenario", "/field", "/runs", "/export/scenario", "/export/metrics"):
            r = c.get(f"/api/sessions/{view}{path}")
            assert r.status_code == 200, (path, r.text)
            assert sid not in r.text, path
        assert c.get(f"/api/sessions/{view}/scenario").json() == before

        for method, path, body in EDITS:
            r = c.request(method, f"/api/sessions/{view}{path}", json=copy.deepcopy(body))
            assert r.status_code == 403, (method, path, r.status_code, r.text)
            assert "view-only" in r.json()["message"], r.json()
        files = [("files", ("m.map", b"type octile\nheight 1\nwidth 1\nmap\n.\n", "text/plain"))]
        assert c.post(f"/api/sessions/{view}/map", files=files).status_code == 403
        assert c.get(f"/api/sessions/{sid}/scenario").json() == before
        assert [r["status"] for r in c.get(f"/api/sessions/{sid}/runs").json()["runs"]] != []

        # the owner still edits, and may close the session (the view token then is gone too)
        r = c.put(f"/api/sessions/{sid}/scenario", json=SMALL | {"goal": [3.1, 3.5]})
        assert r.status_code == 200, r.text
        assert c.get(f"/api/sessions/{view}/scenario").json()["goal"] == [3.1, 3.5]
        assert c.delete(f"/api/sessions/{sid}").status_code == 204
        assert c.get(f"/api/sessions/{view}/scenario").status_code == 404


def test_owner_scene_drags_keep_editing_after_the_view_link_is_used():
    """View-only connections never reach viser's drag handlers (the lab's proxy drops them:
    test_scene_access.py), so sharing the view link does not switch the owner's drags off."""
    with make_client() as c:
        owner = c.post("/api/sessions", json={"scenario": SMALL}).json()
        sid = owner["id"]
        session = c.app.state.manager.get(sid)
        view = owner["view_path"].split("session=")[1].split("&")[0]
        assert c.get(f"/api/sessions/{view}/scenario").status_code == 200
        session._on_scene_edit({"goal": [3.1, 3.5]})
        assert c.get(f"/api/sessions/{sid}/scenario").json()["goal"] == [3.1, 3.5]
