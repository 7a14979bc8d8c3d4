"""Fixtures of the API tests: a small world (20x20 cells) so every solve is quick, and an
app whose scene is a recorder (the viser scene has its own tests in test_scene.py)."""

from __future__ import annotations

import threading
import time

import pytest

SMALL = {
    "name": "small",
    "world": {"width": 4.0, "height": 4.0, "resolution": 0.2},
    "obstacles": [{"kind": "rect", "x": 1.6, "y": 0.0, "w": 0.4, "h": 2.4}],
    "start": [0.7, 0.7],
    "goal": [3.3, 3.3],
    "field": {"bc": "neumann"},
    "robot": {"kind": "point", "mass": 1.0},
}


class RecordingScene:
    """Stands in for LabScene: records every call (name, args) thread-safely."""

    def __init__(self, server=None):
        self.server = server
        self.calls: list[tuple[str, tuple]] = []
        self.lock = threading.Lock()
        self.on_edit = None

    def _rec(name):
        def method(self, *args, **kwargs):
            with self.lock:
                self.calls.append((name, args))
        return method

    set_layout = _rec("set_layout")
    set_field = _rec("set_field")
    begin_runs = _rec("begin_runs")
    push_samples = _rec("push_samples")
    finish_run = _rec("finish_run")
    clear_runs = _rec("clear_runs")
    set_message = _rec("set_message")

    def names(self) -> list[str]:
        with self.lock:
            return [c[0] for c in self.calls]


def make_client(**overrides):
    from fastapi.testclient import TestClient

    from hpfviz.server.app import create_app
    from hpfviz.server.settings import ServerSettings

    scenes: list[RecordingScene] = []

    def factory(server):
        scene = RecordingScene(server)
        scenes.append(scene)
        return scene

    settings = ServerSettings(**{"viser": False, "debounce_s": 0.0, **overrides})
    app = create_app(settings, scene_factory=factory)
    client = TestClient(app)
    client.scenes = scenes
    return client


@pytest.fixture
def client():
    with make_client() as c:
        yield c


@pytest.fixture(scope="module")
def shared():
    """One client and session for the many bad-input cases (they must leave it unchanged)."""
    with make_client() as c:
        r = c.post("/api/sessions", json={"scenario": SMALL})
        assert r.status_code == 201, r.text
        yield c, r.json()["id"]


@pytest.fixture
def session(client):
    r = client.post("/api/sessions", json={"scenario": SMALL})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def wait_runs(client, sid, timeout=60.0):
    """Poll until no run of the session is queued/running; returns the runs."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        runs = client.get(f"/api/sessions/{sid}/runs").json()["runs"]
        if runs and all(r["status"] not in ("queued", "running") for r in runs):
            return runs
        time.sleep(0.05)
    raise AssertionError(f"runs did not finish within {timeout} s: {runs}")
