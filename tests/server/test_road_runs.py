"""The lab runs a road scenario (paper Fig. 13) on the analytic road field, not on a grid field."""

from .conftest import wait_runs


def test_road_preset_runs_on_the_road_field(client):
    r = client.post("/api/sessions", json={"preset": "paper-road"})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    body = {"controllers": [{"controller": "dd-joint"}], "duration": 20}
    r = client.post(f"/api/sessions/{sid}/runs", json=body)
    assert r.status_code == 202, r.text
    (run,) = wait_runs(client, sid, timeout=120)
    # road metrics exist only when the run used the analytic field (its extra_metrics hook)
    assert "road_overshoot" in run["metrics"], sorted(run["metrics"])
    begin = [c for c in client.scenes[-1].calls if c[0] == "begin_runs"][-1]
    assert begin[1][0][0]["params"]["K"] > 0  # the scene gets the gain for its energy plot
