"""A road scenario (paper Fig. 13/20) shows the field its runs use: the analytic road field
sampled on the grid, not the grid HPF the session also solves."""

from __future__ import annotations

import numpy as np
import pytest
import viser

from hpfviz.field.analytic import field_for
from hpfviz.scenario import load_scenario
from hpfviz.server import colormaps as cm
from hpfviz.server.scene import LabScene

from .conftest import make_client


@pytest.fixture
def road_lab():
    scenes = []

    def factory(_server):
        scene = LabScene(viser.ViserServer(host="127.0.0.1", port=0, verbose=False), max_arrows=150, flush_hz=0)
        scenes.append(scene)
        return scene

    from fastapi.testclient import TestClient

    from hpfviz.server.app import create_app
    from hpfviz.server.settings import ServerSettings

    app = create_app(ServerSettings(viser=False, debounce_s=0.0), scene_factory=factory)
    with TestClient(app) as c:
        c.scenes = scenes
        yield c
    for s in scenes:
        s.close()
        s.server.stop()


def _unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.mark.parametrize("preset", ["paper-road", "paper-tracking"])
def test_road_scene_draws_the_road_field(road_lab, preset):
    c = road_lab
    sid = c.post("/api/sessions", json={"preset": preset}).json()["id"]
    assert c.post(f"/api/sessions/{sid}/solve").status_code == 200
    road = field_for(load_scenario(preset))
    scene = c.scenes[-1]
    arrows = scene.server.scene._handle_from_node_name["/field/arrows"].points
    assert len(arrows) > 20
    mid = arrows.mean(axis=1)[:, :2].astype(float)
    d = _unit((arrows[:, 1, :2] - arrows[:, 0, :2]).astype(float))
    expected = road.guidance(mid, t=0.0, unit=True)
    assert np.min(np.sum(d * expected, axis=1)) > 0.999  # every arrow along -grad V of the road
    # heat map: the road potential V = U (-x + k/2 (y - y_ref)^2) on the cell centres
    grid = load_scenario(preset).grid()
    xs, ys = grid.centers()
    X, Y = np.meshgrid(xs, ys)
    V = road.potential_at(np.column_stack([X.ravel(), Y.ravel()]), t=0.0).reshape(grid.shape)
    assert np.array_equal(scene.heatmap_rgb, cm.heatmap_rgb(V, np.ones(grid.shape, bool)))
    # the page's 2D preview shows the same field
    prev = c.get(f"/api/sessions/{sid}/field", params={"size": 32, "arrows": 12}).json()
    a = np.array(prev["arrows"], dtype=float)
    assert np.allclose(a[:, 2:], road.guidance(a[:, :2], t=0.0, unit=True), atol=1e-3)


def test_grid_scenarios_still_show_their_grid_field():
    with make_client() as c:
        from .conftest import SMALL

        sid = c.post("/api/sessions", json={"scenario": SMALL}).json()["id"]
        assert c.post(f"/api/sessions/{sid}/solve").status_code == 200
        session = c.app.state.manager.get(sid)
        drawn = [call[1][0] for call in c.scenes[-1].calls if call[0] == "set_field"]
        assert drawn and drawn[-1] is session.field
