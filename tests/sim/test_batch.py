"""simulate_batch: the same closed loop as single runs, over starts and controllers, both engines."""

import numpy as np
import pytest

from hpfviz.errors import UserError
from hpfviz.field import solve_field
from hpfviz.field.geometry import signed_clearance
from hpfviz.scenario import load_scenario
from hpfviz.sim import free_cell_starts, simulate, simulate_batch


@pytest.fixture(scope="module")
def room():
    sc = load_scenario("paper-room")
    return sc, solve_field(sc)


@pytest.fixture(scope="module")
def starts(room):
    """Six free cells at least 0.3 m from any wall: a robot grazing a wall may touch it or not
    depending on the last bit of rounding, which would make engine comparisons a coin toss."""
    sc, field = room
    pts = free_cell_starts(field, stride=20)
    pts = pts[signed_clearance(pts, sc.shapes(), 10.0, 10.0) > 0.3]
    return pts[np.linspace(0, len(pts) - 1, 6).astype(int)]


CTRLS = [("nadf", {"Bd": 2.5}), ("linear-damping", {"B": 0.2}), ("kinematic", {"scaling": "unit", "a": 0.5})]


def test_batch_equals_single_runs(room, starts):
    sc, field = room
    b = simulate_batch(sc, starts, CTRLS, field=field, duration=40.0, dt=0.02)
    assert b.engine == "numba" and b.status.shape == (3, len(starts))
    for c, (name, params) in enumerate(CTRLS):
        for i, s in enumerate(starts):
            n = 2 if name == "kinematic" else 4
            x0 = np.zeros(n)
            x0[:2] = s
            r = simulate(sc, name, params, field=field, duration=40.0, dt=0.02, x0=x0)
            assert b.status[c, i] == r.status
            assert b.t_end_s[c, i] == pytest.approx(r.t[-1], abs=1e-9)
            assert b.path_length_m[c, i] == pytest.approx(r.metrics["path_length_m"], rel=1e-9, abs=1e-12)
            assert b.min_clearance_m[c, i] == pytest.approx(r.metrics["min_clearance_m"], abs=1e-9)
            np.testing.assert_allclose(b.final_position[c, i], r.positions[-1], atol=1e-9)
            ts = r.metrics["settling_time_s"]
            assert (np.isnan(b.settling_time_s[c, i]) and ts is None) or b.settling_time_s[c, i] == pytest.approx(ts)


def test_numba_and_numpy_engines_agree(room, starts):
    sc, field = room
    a = simulate_batch(sc, starts, CTRLS, field=field, duration=4.0, dt=0.02, engine="numba", record_every=25)
    b = simulate_batch(sc, starts, CTRLS, field=field, duration=4.0, dt=0.02, engine="numpy", record_every=25)
    assert b.engine == "numpy"
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_allclose(a.final_position, b.final_position, atol=1e-9)
    np.testing.assert_allclose(a.trajectories, b.trajectories, atol=1e-9)
    assert a.trajectories.shape[:2] == (3, len(starts)) and a.robot_steps == b.robot_steps


def test_parallel_kernel_equals_serial(room):
    """Large batches run the thread-parallel kernel: the same numbers as the serial one."""
    from hpfviz.sim import kernels

    sc, field = room
    pts = free_cell_starts(field, stride=9)[: kernels.PARALLEL_MIN_ROBOTS]
    big = simulate_batch(sc, pts, "nadf", field=field, duration=2.0, dt=0.02)
    small = [simulate_batch(sc, pts[i:i + 100], "nadf", field=field, duration=2.0, dt=0.02) for i in (0, 100, 200)]
    np.testing.assert_array_equal(big.final_position[0], np.concatenate([s.final_position[0] for s in small]))


def test_success_rate_and_json(room, starts):
    sc, field = room
    b = simulate_batch(sc, starts, "nadf", field=field, duration=5.0, dt=0.05)
    assert b.success_rate().shape == (1,) and 0.0 <= b.success_rate()[0] <= 1.0
    doc = b.to_json()
    assert doc["controllers"] == ["nadf"] and len(doc["status"][0]) == len(starts)
    assert b.robot_steps_per_s > 0


def test_free_cell_starts_are_free(room):
    _, field = room
    pts = free_cell_starts(field, stride=10)
    cells = field.grid.cell_of(pts)
    assert field.free[cells[:, 0], cells[:, 1]].all() and len(pts) > 100


def test_batch_errors(room):
    sc, field = room
    with pytest.raises(UserError, match="engine"):
        simulate_batch(sc, None, "nadf", field=field, engine="gpu")
    with pytest.raises(UserError, match="starts"):
        simulate_batch(sc, np.zeros((3, 3)), "nadf", field=field, duration=1.0)
    with pytest.raises(UserError, match="unknown controller"):
        simulate_batch(sc, None, ["nadf", "bogus"], field=field)
