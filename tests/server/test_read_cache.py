"""The hot read paths (scenario GET, field preview) are encoded once per change and served
from the cache until the next edit or field; what they return is what they returned before."""

from __future__ import annotations

from hpfviz.scenario import Scenario
from hpfviz.server import engine

from .conftest import SMALL, make_client


def test_scenario_and_preview_are_computed_once_per_change(monkeypatch):
    dumps, previews = [], []
    real_dump, real_preview = Scenario.model_dump_json, engine.field_preview
    monkeypatch.setattr(Scenario, "model_dump_json", lambda self, **kw: (dumps.append(1), real_dump(self, **kw))[1])
    monkeypatch.setattr(engine, "field_preview", lambda *a, **kw: (previews.append(1), real_preview(*a, **kw))[1])
    with make_client() as c:
        sid = c.post("/api/sessions", json={"scenario": SMALL}).json()["id"]
        assert c.post(f"/api/sessions/{sid}/solve").status_code == 200
        a, b = (c.get(f"/api/sessions/{sid}/scenario") for _ in range(2))
        assert a.content == b.content and a.headers["X-Revision"] == b.headers["X-Revision"] == "0"
        assert Scenario.model_validate(a.json()) == Scenario.model_validate(SMALL)
        assert len(dumps) == 1
        p1, p2 = (c.get(f"/api/sessions/{sid}/field", params={"size": 16, "arrows": 8}) for _ in range(2))
        assert p1.content == p2.content and p1.json()["ready"] and p1.json()["revision"] == 0
        assert len(previews) == 1
        c.get(f"/api/sessions/{sid}/field", params={"size": 20, "arrows": 8})  # another size: its own entry
        assert len(previews) == 2

        r = c.put(f"/api/sessions/{sid}/obstacles/0", json={"kind": "rect", "x": 1.2, "y": 0.0, "w": 0.4, "h": 2.4})
        assert r.status_code == 200
        got = c.get(f"/api/sessions/{sid}/scenario")
        assert got.headers["X-Revision"] == "1" and got.json()["obstacles"][0]["x"] == 1.2
        p3 = c.get(f"/api/sessions/{sid}/field", params={"size": 16, "arrows": 8})  # waits for the new field
        assert p3.json()["revision"] == 1 and p3.json()["potential"] != p1.json()["potential"]
        assert len(previews) == 3
        session = c.app.state.manager.get(sid)
        expected = real_preview(session.field, max_side=16, arrows_side=8)
        assert p3.json()["arrows"] == expected["arrows"] and p3.json()["potential"] == expected["potential"]
