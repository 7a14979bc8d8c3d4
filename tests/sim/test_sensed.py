"""Sensed and moving-world runs (hpfviz.sim.sensed): the robot re-plans on what it has seen.

Layouts are random rects and disks in a 3 m x 3 m world on a 30 x 30 grid (h = 0.1 m), the
obstacles inflated by 1.5 h (a robot radius of 1.5 cells); the lidar has 1 m range, 360 deg,
180 rays at 10 Hz, and unknown cells count as free.  The margin matters: at 0.75 h (enough on the
known map, tests/sim/test_property_kinematic.py) the belief is sound but not complete where the
robot sees a wall obliquely or a disk at grazing angles, and 12 of 65 layouts collided (docs/sensing.md).  "Reaches"
means ends within a cell of the goal: on short runs the robot stops at the goal cell's edge before
the 2 % settling band, on the known map alike.  Measured rates are printed (``pytest -s``) and quoted in
docs/sensing.md.
"""

import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from hpfviz.scenario import Scenario, load_scenario
from hpfviz.sensing import OCCUPIED, replay
from hpfviz.sim import METRIC_NAMES, simulate
from hpfviz.sim.result import STATUSES

W, H = 3.0, 0.1
LIDAR = {"range": 1.0, "rays": 180}
KIN = ("kinematic", {"scaling": "unit", "a": 1.0})


def layout(seed: int, n_obstacles: int, sensor=LIDAR, inflate: float = 1.5 * H) -> Scenario:
    rng = np.random.default_rng(seed)
    obstacles = []
    for _ in range(n_obstacles):
        if rng.random() < 0.6:
            w, h = rng.uniform(0.2, 1.0, 2)
            obstacles.append({"kind": "rect", "x": rng.uniform(0, W - w), "y": rng.uniform(0, W - h), "w": w, "h": h})
        else:
            obstacles.append({"kind": "circle", "x": rng.uniform(0.3, W - 0.3), "y": rng.uniform(0.3, W - 0.3),
                              "r": rng.uniform(0.1, 0.4)})
    start, goal = rng.uniform(0.15, W - 0.15, 2), rng.uniform(0.15, W - 0.15, 2)
    return Scenario.model_validate({"world": {"width": W, "height": W, "resolution": H}, "obstacles": obstacles,
                                    "start": start.tolist(), "goal": goal.tolist(),
                                    "field": {"inflate": inflate}, "sensor": sensor})


def navigable(sc: Scenario) -> bool:
    try:
        sc.check_layout()
    except ValidationError:
        return False
    return True


def depth(sc: Scenario, positions: np.ndarray) -> float:
    """Smallest signed distance of the positions to the exact obstacles (> 0: never inside one)."""
    shapes = sc.shapes()
    return float(np.min([s.signed_distance(positions) for s in shapes])) if shapes else math.inf


def check_kinematic_sensed(sc: Scenario) -> None:
    r = simulate(sc, *KIN, duration=30.0)
    assert r.status in ("reached", "timeout") and r.metrics["final_distance_m"] <= H, (r.status, r.events[-1])
    assert depth(sc, r.positions) > 0.0
    # an obstacle the start's scan could not see, passed within half the range: the robot re-planned
    shapes = sc.shapes()
    p = r.positions[::5]
    start = np.array([sc.start])
    rng_m = sc.sensor.range
    for s in shapes:
        if s.signed_distance(start)[0] > rng_m and s.signed_distance(p).min() < 0.5 * rng_m:
            assert r.metrics["replans"] >= 1, r.metrics
            break


@pytest.mark.slow
@settings(max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 6))
def test_kinematic_sensed_reaches_every_reachable_goal_and_never_collides(seed, n):
    sc = layout(seed, n)
    if navigable(sc):
        check_kinematic_sensed(sc)


@pytest.mark.parametrize("seed, n", [(3, 4), (5, 6)])
def test_kinematic_sensed_fixed_layouts(seed, n):
    sc = layout(seed, n)
    assert navigable(sc)
    check_kinematic_sensed(sc)


def test_a_discovered_obstacle_makes_the_robot_re_plan():
    """A wall across the way, 2 m from the start: unseen at t = 0 (range 1 m), found on the way."""
    sc = Scenario.model_validate({"world": {"width": 6.0, "height": 3.0, "resolution": H},
                                  "obstacles": [{"kind": "rect", "x": 3.0, "y": 0.0, "w": 0.2, "h": 2.2}],
                                  "start": [0.5, 1.0], "goal": [5.5, 1.0], "field": {"inflate": 1.5 * H},
                                  "sensor": LIDAR})
    r = simulate(sc, *KIN, duration=40.0)
    assert r.status == "reached" and r.metrics["replans"] >= 1
    assert r.history.replan_times[0] > 0.5  # the wall came into range on the way, not at the start
    assert depth(sc, r.positions) > 0.0
    known = simulate(sc.model_copy(update={"sensor": None}), *KIN, duration=40.0)
    assert r.metrics["path_length_m"] > known.metrics["path_length_m"]  # optimism costs a detour


def test_an_unchanged_belief_skips_the_re_solve():
    """An empty room: the walls are known, no cell ever turns occupied, so the first field is the only one."""
    sc = Scenario.model_validate({"world": {"width": W, "height": W, "resolution": H},
                                  "start": [0.5, 0.5], "goal": [2.5, 2.5], "sensor": LIDAR})
    r = simulate(sc, *KIN, duration=20.0)
    assert r.status == "reached" and r.metrics["replans"] == 0 and r.history.replan_times == ()
    assert len(r.history.diffs) > 1  # the belief did change (cells seen free), the mask did not
    assert r.metrics["discovered_cells"] > 0 and r.metrics["unknown_cells_final"] >= 0


def test_a_goal_walled_off_by_a_discovered_obstacle_ends_unreachable():
    ring = [{"kind": "rect", "x": 3.6, "y": 0.6, "w": 1.8, "h": 0.2}, {"kind": "rect", "x": 3.6, "y": 2.2, "w": 1.8,
                                                                       "h": 0.2},
            {"kind": "rect", "x": 3.6, "y": 0.6, "w": 0.2, "h": 1.8}, {"kind": "rect", "x": 5.2, "y": 0.6, "w": 0.2,
                                                                       "h": 1.8}]
    sc = Scenario.model_validate({"world": {"width": 6.0, "height": 3.0, "resolution": H}, "obstacles": ring,
                                  "start": [0.5, 1.5], "goal": [4.5, 1.5], "field": {"inflate": 1.5 * H},
                                  "sensor": {"range": 1.5, "rays": 180}})
    r = simulate(sc, *KIN, duration=60.0)
    assert r.status == "unreachable", (r.status, r.metrics["duration_s"])
    ev = r.events[-1]
    assert ev["kind"] == "unreachable" and 0.0 < ev["t"] < 60.0 and r.metrics["duration_s"] == pytest.approx(ev["t"])
    assert depth(sc, r.positions) > 0.0
    assert "unreachable" in STATUSES


def test_the_history_replays_the_belief_and_the_run_is_deterministic():
    sc = layout(3, 4, sensor={**LIDAR, "noise_std": 0.01})
    a = simulate(sc, *KIN, duration=10.0, seed=7)
    b = simulate(sc, *KIN, duration=10.0, seed=7)
    np.testing.assert_array_equal(a.states, b.states)
    assert a.history.replan_times == b.history.replan_times and len(a.history.diffs) == len(b.history.diffs)
    final = replay(a.history.belief_shape, a.history.diffs)
    assert (final == OCCUPIED).sum() > 0
    doc = a.to_json()
    assert doc["history"]["belief_shape"] == [30, 30] and len(doc["history"]["diffs"]) == len(a.history.diffs)
    assert "history" not in a.to_json(series=False)


def test_every_run_carries_the_re_planning_metrics():
    sc = layout(3, 4)
    known = simulate(sc.model_copy(update={"sensor": None}), *KIN, duration=5.0)
    assert list(known.metrics) == list(METRIC_NAMES) and known.history is None
    assert known.metrics["replans"] == 0 and known.metrics["resolve_ms_median"] is None
    assert known.metrics["discovered_cells"] is None and known.metrics["unknown_cells_final"] is None
    sensed = simulate(sc, *KIN, duration=5.0)
    assert list(sensed.metrics) == list(METRIC_NAMES)
    if sensed.metrics["replans"]:
        assert 0 < sensed.metrics["resolve_ms_median"] <= sensed.metrics["resolve_ms_p95"]


def test_sensed_runs_refuse_the_other_engines():
    from hpfviz.errors import UserError

    sc = layout(3, 4)
    with pytest.raises(UserError, match="rk4"):
        simulate(sc, *KIN, duration=1.0, method="scipy")
    with pytest.raises(UserError, match="integration rate"):
        simulate(layout(3, 4, sensor={**LIDAR, "rate_hz": 200}), *KIN, duration=1.0, dt=0.01)


# ----------------------------------------------------------------------- moving obstacles
def crossing(seed: int) -> Scenario:
    """A disk crossing the corridor between start and goal, at a random place, phase and speed."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(2.0, 4.0)
    v = rng.uniform(0.3, 0.8) * rng.choice([-1.0, 1.0])
    return Scenario.model_validate({
        "world": {"width": 6.0, "height": 3.0, "resolution": H}, "start": [0.5, 1.5], "goal": [5.5, 1.5],
        "obstacles": [{"kind": "circle", "x": x, "y": rng.uniform(0.4, 2.6), "r": 0.25,
                       "motion": {"kind": "linear", "velocity": [0.0, v], "bounce": True}}],
        "field": {"inflate": 0.1, "replan_hz": 5.0}})


def collision_rate(seeds, controller=KIN) -> float:
    hits = 0
    for s in seeds:
        r = simulate(crossing(s), *controller, duration=30.0)
        hits += r.status == "collided"
    return hits / len(seeds)


def test_full_knowledge_moving_world_re_plans_and_collides_with_the_moving_geometry():
    sc = crossing(1)
    r = simulate(sc, *KIN, duration=30.0)
    assert r.metrics["replans"] > 5 and r.metrics["discovered_cells"] is None
    assert np.all(np.diff(r.history.replan_times) >= 0.2 - 1e-9)  # at most field.replan_hz = 5 Hz
    mover = sc.world_geometry().movers[0]
    i = np.arange(0, len(r.t), 10)
    d = [float(mover.shape_at(float(r.t[k])).signed_distance(r.positions[k:k + 1])[0]) for k in i]
    assert r.status != "collided" or min(d) < 1e-6  # a collision is one with where the mover really is


@pytest.mark.slow
def test_a_crossing_mover_is_avoided_in_the_common_case():
    rate = collision_rate(range(20))
    print(f"\nkinematic robot, full knowledge, one crossing mover at 5 Hz re-planning: collision rate {rate:.0%} "
          "over 20 seeds")
    assert rate <= 0.2


@pytest.mark.slow
@pytest.mark.parametrize("params", [{}, {"scaling": "unit"}])
def test_nadf_collision_rate_with_a_sensor_beside_the_known_map(params):
    """Measured and printed, not hidden: NADF on the random layouts, with the lidar and on the known
    map.  With the raw scaling (K = 2) NADF grazes walls on the known map already (apf-trap's
    lesson); the assertion only says that sensing does not make it much worse."""
    sensed = known = n = 0
    for seed in range(40):
        sc = layout(seed, 1 + seed % 5)
        if not navigable(sc):
            continue
        n += 1
        sensed += simulate(sc, "nadf", params, duration=30.0).status == "collided"
        known += simulate(sc.model_copy(update={"sensor": None}), "nadf", params, duration=30.0).status == "collided"
    print(f"\nNADF {params or 'raw K=2'} collision rate over {n} layouts: sensed {sensed / n:.0%}, "
          f"known map {known / n:.0%}")
    assert n >= 20 and sensed / n <= known / n + 0.2


# ----------------------------------------------------------------------- presets and CLI
@pytest.mark.parametrize("name", ["sensor-office", "moving-crowd"])
def test_the_sensing_presets(name):
    sc = load_scenario(name)
    assert len(sc.description) > 200
    assert (sc.sensor is not None) == (name == "sensor-office")
    assert any(o.motion is not None for o in sc.obstacles) == (name == "moving-crowd")


def run_cli(*args):
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = {**os.environ, "PYTHONPATH": root}
    return subprocess.run([sys.executable, "-m", "hpfviz", *args], capture_output=True, text=True, env=env,
                          cwd=root, timeout=300)


@pytest.mark.slow
def test_cli_sensor_flag(tmp_path):
    path = tmp_path / "sc.json"
    sc = layout(3, 4, sensor=None)
    path.write_text(sc.model_dump_json())
    out = run_cli("simulate", str(path), "--controller", "kinematic:scaling=\"unit\"", "--param", "a=1",
                  "--duration", "15", "--sensor", "range=1,rays=90", "--json")
    assert out.returncode == 0, out.stderr
    run = json.loads(out.stdout)["runs"][0]
    assert run["status"] in STATUSES and run["metrics"]["discovered_cells"] > 0
    assert {"replans", "resolve_ms_median", "resolve_ms_p95", "unknown_cells_final"} <= set(run["metrics"])
    for bad, needle in (("rays=0", "sensor.rays"), ("rate_hz=500", "rate_hz")):
        out = run_cli("simulate", str(path), "--duration", "1", "--sensor", bad)
        assert out.returncode == 2 and needle in out.stderr and "Traceback" not in out.stderr, (bad, out.stderr)


@pytest.mark.parametrize("bad, needle", [("rays=5000", "sensor.rays: Input should be less than or equal to 4096"),
                                         ("range=-1", "sensor.range: Input should be greater than 0"),
                                         ("fov_deg=400", "sensor.fov_deg: Input should be less than or equal to 360"),
                                         ("noise_std=-0.1", "sensor.noise_std"), ("colour=3", "unknown key 'colour'"),
                                         ("range", "KEY=VALUE")])
def test_sensor_flag_values_name_the_field_and_the_limit(bad, needle):
    from hpfviz.cli.sensor import with_sensor
    from hpfviz.errors import UserError

    with pytest.raises(UserError, match=re.escape(needle)):
        with_sensor(layout(3, 4, sensor=None), bad)


def test_replan_hz_is_validated():
    base = {"world": {"width": W, "height": W, "resolution": H}, "start": [0.5, 0.5], "goal": [2.5, 2.5]}
    assert Scenario.model_validate(base).field.replan_hz == 5.0
    for bad in (0, -1, 1000):
        with pytest.raises(ValidationError, match="replan_hz"):
            Scenario.model_validate({**base, "field": {"replan_hz": bad}})


# ----------------------------------------------------------- the flatness remedy on first use
def paper_room_sensed(n: int) -> Scenario:
    d = json.loads(load_scenario("paper-room").model_dump_json())
    h = d["world"]["width"] / n
    d["world"]["resolution"] = h
    d["field"]["inflate"] = 1.5 * h
    d["sensor"] = {"kind": "lidar", "range": 3.0, "rays": 180, "rate_hz": 10.0}
    return Scenario.model_validate(d)


@pytest.mark.parametrize("case", ["sensor-office", "paper-room-nadf", "layout", "moving-crowd"])
def test_a_deferred_flatness_remedy_leaves_the_run_unchanged(monkeypatch, case):
    """Re-plans leave the remedy pending (hpfviz.field.deferred); the run must be the one with
    every re-plan remedied at once, bit for bit."""
    import hpfviz.field.deferred as deferred
    import hpfviz.sim.sensed as sensed

    if case == "sensor-office":
        sc, ctrl, duration = load_scenario("sensor-office"), KIN, 40.0
    elif case == "paper-room-nadf":  # the robot reaches its goal: its re-plans are flat far away
        sc, ctrl, duration = paper_room_sensed(64), ("nadf", {"scaling": "unit"}), 60.0
    elif case == "moving-crowd":  # full knowledge: the re-plan checks must not run the pending remedy
        sc, ctrl, duration = load_scenario("moving-crowd"), ("nadf", {"scaling": "unit"}), 30.0
    else:
        sc, ctrl, duration = layout(11, 6), KIN, 20.0
    applied = []
    real = deferred.remedied
    monkeypatch.setattr(deferred, "remedied", lambda *a: applied.append(1) or real(*a))
    runs = {}
    for flag in (False, True):
        monkeypatch.setattr(sensed, "DEFER_REMEDY", flag)
        applied.clear()
        runs[flag] = (simulate(sc, *ctrl, duration=duration), len(applied))
    (a, _), (b, n_applied) = runs[False], runs[True]
    assert a.metrics["replans"] >= 3
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.controls, b.controls)
    assert a.events == b.events and a.status == b.status
    assert a.history.replan_times == b.history.replan_times
    drop = ("resolve_ms_median", "resolve_ms_p95")
    same = [k for k in a.metrics if k not in drop]
    assert [a.metrics[k] for k in same] == [b.metrics[k] for k in same]
    assert n_applied < a.metrics["replans"] // 2  # most remedies were never needed


def test_a_late_remedy_of_an_exactly_flat_pocket_is_the_remedy_at_once():
    """A re-plan's exactly constant pocket gets its escape flow without a nested level; applying a
    deferred remedy must give it too (the faces of a ``flatness="relative"`` solve, bit for bit)."""
    from hpfviz.field.deferred import defer
    from hpfviz.field.engine import solve
    from hpfviz.field.replan import plan_mask

    sc = layout(11, 6)
    r = simulate(sc, *KIN, duration=1.5)
    grid, radius, goal = sc.grid(), sc.terminal_radius(), tuple(sc.goal)
    escapes = 0
    for t in r.history.replan_times:
        mask = replay(r.history.belief_shape, r.history.diffs, until=t) == OCCUPIED
        p = r.positions[int(np.searchsorted(r.t, t))]
        start = (float(p[0]), float(p[1]))
        m = plan_mask(mask, grid, start, goal, radius)
        full = solve(m, grid, start, goal, terminal_radius=radius)
        raw = solve(m, grid, start, goal, terminal_radius=radius, flatness="none")
        late = defer(raw).apply()
        np.testing.assert_array_equal(late.faces, full.faces)
        np.testing.assert_array_equal(late.descent, full.descent)
        assert late.stats == full.stats
        escapes += full.stats.remedy_levels == 0 and not np.array_equal(full.faces, raw.faces)
    assert escapes >= 1  # the case this test is about occurred
