"""The scene's sensing layer: a sensed run's belief, field arrows, rays and movers at the
playhead, read back from what was sent through viser's handles; scrubbing back shows the earlier
belief and field."""

from __future__ import annotations

import time

import numpy as np
import pytest
import viser

from hpfviz.scenario import Scenario
from hpfviz.sensing import OCCUPIED, UNKNOWN
from hpfviz.server import engine
from hpfviz.server.scene import LabScene
from hpfviz.server.scene.sensing import BELIEF_RGBA, belief_rgba

SENSED = {
    "name": "small-sensed", "world": {"width": 4.0, "height": 4.0, "resolution": 0.2},
    "obstacles": [{"kind": "rect", "x": 1.6, "y": 0.0, "w": 0.4, "h": 2.4},
                  {"kind": "circle", "x": 3.4, "y": 1.0, "r": 0.2,
                   "motion": {"kind": "linear", "velocity": [0.0, 0.5], "bounce": True}}],
    "start": [0.7, 0.7], "goal": [3.3, 3.3], "field": {"bc": "neumann"},
    "robot": {"kind": "point", "mass": 1.0},
    "sensor": {"kind": "lidar", "range": 0.8, "rays": 60, "rate_hz": 10, "unknown": "free"},
}


@pytest.fixture(scope="module")
def sensed_run():
    """The scenario, its known-map field and a recorded sensed run: (chunks, result)."""
    sc = Scenario.model_validate(SENSED)
    field = engine.solve(sc)
    chunks: list[tuple] = []
    res = engine.run_streaming(sc, field, "kinematic", {"scaling": "unit", "a": 1.0}, duration=30, dt=None,
                               max_samples=20_000, chunk_s=0.5,
                               on_chunk=lambda t, x, u, extra: chunks.append((t, x, u, extra)))
    return sc, field, chunks, res


@pytest.fixture
def lab():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    scene = LabScene(server, max_arrows=120, flush_hz=0, chunk_segments=50, plot_points=100)
    yield scene
    scene.close()
    server.stop()


def _belief_pixels(scene) -> np.ndarray:
    """The belief image the scene sent, decoded back to states by its colours."""
    img = scene.sensing.belief_image
    out = np.full(img.shape[:2], -1)
    for k, c in BELIEF_RGBA.items():
        out[np.all(img == np.array(c, np.uint8), axis=-1)] = k
    assert (out >= 0).all()
    return out


def test_belief_rays_field_and_movers_follow_the_playhead(lab, sensed_run):
    sc, field, chunks, res = sensed_run
    assert res.status == "reached" and res.metrics["replans"] >= 2
    lab.set_layout(sc)
    lab.set_field(field, sc)
    known_arrows = lab.fields.arrows.points.copy()
    lab.begin_runs([{"id": "r1", "controller": "kinematic", "color": "#0072B2", "robot": "point"}])
    for t, x, u, extra in chunks:
        lab.push_samples("r1", t, x, u, extra)
    lab.flush()
    end = lab.sensing.report()
    assert end["run"] == "r1" and end["t"] == pytest.approx(res.t[-1])
    assert end["discovered_cells"] == res.metrics["discovered_cells"]
    assert end["unknown"] == res.metrics["unknown_cells_final"]
    assert end["replans"] == res.metrics["replans"] == end["field_index"]
    pix = _belief_pixels(lab)
    assert (pix == OCCUPIED).sum() == end["occupied"] > 0 and (pix == UNKNOWN).sum() == end["unknown"]
    end_arrows = lab.fields.arrows.points.copy()
    assert not np.array_equal(end_arrows, known_arrows)  # the re-solved field, not the known map's
    assert lab.sensing.rays.points.shape == (60, 2, 3) and end["rays"] == 60
    # the mover moved with the playhead (0.5 m/s upwards, bouncing)
    (mover,) = lab.layout.movers
    assert float(mover.position[1]) != 0.0 and end["movers"][0][1] == pytest.approx(float(mover.position[1]))

    lab.seek(0.0)  # scrub back: the first scan's belief, the first field
    lab.flush()
    first = lab.sensing.report()
    assert first["t"] == 0.0 and first["field_index"] == 0 and first["replans"] == 0
    assert first["discovered_cells"] < end["discovered_cells"]
    assert int((_belief_pixels(lab) != UNKNOWN).sum()) == first["discovered_cells"]
    assert not np.array_equal(lab.fields.arrows.points, end_arrows)
    assert tuple(float(c) for c in mover.position[:2]) == (0.0, 0.0)

    lab.clear_runs()
    assert lab.sensing.report() == {} and not lab.sensing.belief.visible


def test_belief_colours_are_three_distinct_states():
    b = np.array([[UNKNOWN, 1], [OCCUPIED, UNKNOWN]], np.uint8)
    img = belief_rgba(b)
    assert img.shape == (2, 2, 4) and img.dtype == np.uint8
    assert len({tuple(c) for c in BELIEF_RGBA.values()}) == 3
    assert tuple(img[0, 0]) == tuple(img[1, 1]) == BELIEF_RGBA[UNKNOWN]
    assert tuple(img[1, 0]) == BELIEF_RGBA[OCCUPIED]


def test_the_metrics_table_shows_the_sensing_rows_only_for_sensed_runs():
    from types import SimpleNamespace

    from hpfviz.server.panels import metric_rows

    plain = {"path_length_m": 3.0, "replans": 0, "resolve_ms_median": None, "discovered_cells": None}
    sensed = {"path_length_m": 4.0, "replans": 7, "resolve_ms_median": 12.5, "discovered_cells": 300}
    keys = [k for k, _ in metric_rows([SimpleNamespace(metrics=plain)])]
    assert keys == ["path_length_m"]
    rows = dict(metric_rows([SimpleNamespace(metrics=plain), SimpleNamespace(metrics=sensed)]))
    assert rows["replans"] == "re-plans" and rows["resolve_ms_median"] == "re-solve median [ms]"
    assert "discovered_cells" in rows


def _marks(handle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x grid, the run's distance line, its re-plan series)`` of a distance plot with one run."""
    x, line, marks = handle.data
    return np.asarray(x), np.asarray(line), np.asarray(marks)


def test_the_distance_plot_marks_each_replan_on_the_runs_line(lab, sensed_run):
    sc, field, chunks, res = sensed_run
    track = chunks[0][3]["sensing"]
    replans = np.asarray(track.replan_times)
    assert len(replans) == res.metrics["replans"] >= 2
    lab.set_field(field, sc)
    lab.begin_runs([{"id": "r1", "controller": "kinematic", "color": "#0072B2", "robot": "point"}])
    for t, x, u, extra in chunks:
        lab.push_samples("r1", t, x, u, extra)
    lab.flush()
    h = lab.plots.handles["distance"]
    labels = [s["label"] for s in h.series]
    assert labels == ["t [s]", "kinematic", "kinematic re-plans"]
    mark = h.series[2]
    # points only, left out of the y auto-range (uPlot's range does not survive NaN)
    assert mark["width"] == 0 and mark["auto"] is False and mark["points"]["show"] is True
    assert mark["stroke"] == mark["points"]["stroke"] == h.series[1]["stroke"]
    x, line, marks = _marks(h)
    assert np.all(np.diff(x) > 0) and x[-1] == pytest.approx(res.t[-1])
    shown = ~np.isnan(marks)
    assert np.array_equal(x[shown], replans)  # every re-plan, at its own time
    d = np.hypot(res.states[:, 0] - sc.goal[0], res.states[:, 1] - sc.goal[1])
    assert np.allclose(marks[shown], np.interp(replans, res.t, d), rtol=1e-12)
    assert np.array_equal(marks[shown], line[shown])  # on the run's line
    assert np.allclose(line, np.interp(x, res.t, d), rtol=1e-12)
    # the other plots share the grid; their series count is unchanged
    assert all(np.array_equal(lab.plots.handles[k].data[0], x) for k in lab.plots.handles)
    assert len(lab.plots.handles["speed"].data) == 2

    half = float(replans[len(replans) // 2])
    lab.seek(half)  # scrub back: only the re-plans up to the playhead
    lab.flush()
    x, _, marks = _marks(h)
    assert x[-1] == pytest.approx(half)
    assert np.array_equal(x[~np.isnan(marks)], replans[replans <= half])
    data = lab.plot_data()  # the read-back answers what was sent
    assert np.array_equal(data["distance"][2], marks, equal_nan=True)


def test_replan_marks_are_redrawn_at_the_plot_rate_while_live(lab, sensed_run):
    sc, field, chunks, res = sensed_run
    replans = np.asarray(chunks[0][3]["sensing"].replan_times)
    lab.plots.interval = 0.4
    lab.set_field(field, sc)
    lab.begin_runs([{"id": "r1", "controller": "kinematic", "color": "#0072B2", "robot": "point"}])
    t_cut = float(replans[len(replans) // 2])
    head = [c for c in chunks if c[0][-1] <= t_cut]
    for t, x, u, extra in head:
        lab.push_samples("r1", t, x, u, extra)
    lab.flush()
    h = lab.plots.handles["distance"]
    x0, _, m0 = _marks(h)
    n0 = int((~np.isnan(m0)).sum())
    assert n0 == int((replans <= x0[-1] + 1e-9).sum()) >= 1
    for t, x, u, extra in chunks[len(head):]:
        lab.push_samples("r1", t, x, u, extra)
    lab.flush()  # within the interval: the plot waits (owed), the playhead moved on
    assert lab.playhead == pytest.approx(res.t[-1])
    assert np.array_equal(_marks(h)[2], m0, equal_nan=True)
    time.sleep(0.45)
    lab.flush()
    x1, _, m1 = _marks(h)
    assert x1[-1] == pytest.approx(res.t[-1])
    assert int((~np.isnan(m1)).sum()) == len(replans) > n0
