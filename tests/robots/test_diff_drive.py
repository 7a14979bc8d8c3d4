"""Differential-drive models (eq. 8-9, 11-12) against closed-form motions, invariants, slip."""

import math

import numpy as np
import pytest

from hpfviz.robots import MODELS
from hpfviz.robots.diff_drive import (
    DiffDriveParams,
    apply_slip,
    dynamics,
    heading_error,
    kinematics,
    wrap_angle,
)

P = DiffDriveParams(mass=2.0, wheel_radius=0.1, width=0.5)


@pytest.mark.parametrize("inertia", ["paper", "physical"])
def test_matrices_invert_exactly(inertia):
    p = DiffDriveParams(mass=1.7, wheel_radius=0.07, width=0.33, inertia=inertia)
    np.testing.assert_allclose(p.A() @ p.A_inv(), np.eye(2), atol=1e-12)
    np.testing.assert_allclose(p.B() @ p.B_inv(), np.eye(2), atol=1e-12)


def test_matrices_as_printed():
    r, W, M = P.wheel_radius, P.width, P.mass
    np.testing.assert_allclose(P.A(), [[r / 2, r / 2], [r / W, -r / W]])
    np.testing.assert_allclose(P.B(), np.array([[1 / r, 1 / r], [-4 * r / W**3, 4 * r / W**3]]) / M)


def test_constant_wheel_speeds_trace_the_exact_arc_at_fourth_order(rk4):
    wheels = np.array([[12.0, 8.0]])  # rad/s
    v, w = P.A() @ wheels[0]
    x0 = np.array([[1.0, -2.0, 0.3]])
    T = 3.0

    def exact(t):
        th = 0.3 + w * t
        return np.array([1.0 + v / w * (np.sin(th) - np.sin(0.3)), -2.0 - v / w * (np.cos(th) - np.cos(0.3)), th])

    errs = []
    for dt in (0.2, 0.1):
        _, xs = rk4(lambda t, s: kinematics(s, wheels, P), x0, T, dt)
        errs.append(np.abs(xs[-1, 0] - exact(T)).max())
    # turning radius R = (W/2)(wR+wL)/(wR-wL)
    np.testing.assert_allclose(v / w, P.width / 2 * 20 / 4)
    assert errs[1] < 1e-5
    assert 12 < errs[0] / errs[1] < 20  # fourth order


def test_right_wheel_faster_turns_left_kinematically():
    d = kinematics(np.zeros((1, 3)), np.array([[2.0, 1.0]]), P)
    assert d[0, 2] > 0


def test_equal_torques_drive_straight_with_exact_parabola(rk4):
    T = np.array([[0.3, 0.3]])
    a = 0.6 / (P.mass * P.wheel_radius)
    x0 = np.array([[0.0, 0.0, 0.7, 0.0, 0.0]])
    _, xs = rk4(lambda t, s: dynamics(s, T, P), x0, 2.0, 0.05)
    s = 0.5 * a * 2.0**2
    np.testing.assert_allclose(xs[-1, 0], [s * np.cos(0.7), s * np.sin(0.7), 0.7, 2.0 * a, 0.0], atol=1e-10)


@pytest.mark.parametrize("inertia, sign", [("paper", -1.0), ("physical", 1.0)])
def test_opposite_torques_spin_in_place(rk4, inertia, sign):
    """The printed B (paper) turns clockwise on a right-wheel torque, the physical model
    counter-clockwise as eq. 9's kinematics do (docs/controllers.md)."""
    p = DiffDriveParams(mass=2.0, wheel_radius=0.1, width=0.5, inertia=inertia)
    T = np.array([[0.2, -0.2]])
    alpha = (p.B() @ T[0])[1]
    assert np.sign(alpha) == sign
    _, xs = rk4(lambda t, s: dynamics(s, T, p), np.zeros((1, 5)), 1.5, 0.05)
    np.testing.assert_allclose(xs[-1, 0, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(xs[-1, 0, 2], 0.5 * alpha * 1.5**2, rtol=1e-10)


def test_physical_model_is_power_consistent():
    """d/dt (M v²/2 + I w²/2) equals the wheel power T_R omega_R + T_L omega_L (omega = A^-1 (v, w))
    for the physical inertia; the printed B is not (its turning row is odd)."""
    rng = np.random.default_rng(3)
    state = np.column_stack([rng.normal(size=(50, 3)), rng.normal(size=(50, 2))])
    T = rng.normal(size=(50, 2))
    for inertia, consistent in (("physical", True), ("paper", False)):
        p = DiffDriveParams(mass=1.3, wheel_radius=0.09, width=0.45, inertia=inertia)
        d = dynamics(state, T, p)
        v, w = state[:, 3], state[:, 4]
        dke = p.mass * v * d[:, 3] + p.yaw_inertia * w * d[:, 4]
        power = np.sum(T * (state[:, 3:5] @ p.A_inv().T), axis=1)
        assert np.allclose(dke, power, atol=1e-10) == consistent


def test_wrap_and_heading_error():
    np.testing.assert_allclose(wrap_angle([0.0, math.pi, -math.pi, 3 * math.pi, 0.5 - 4 * math.pi]),
                               [0.0, math.pi, math.pi, math.pi, 0.5], atol=1e-12)
    ug = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, 0.0]])
    e = heading_error(np.array([0.2, 0.0, -3.0, 1.0]), ug)
    np.testing.assert_allclose(e, [0.2, -math.pi / 2, math.pi - 3.0, 0.0], atol=1e-12)


def test_slip_zeroes_the_wheel_only_inside_the_window():
    u = np.array([[3.0, 4.0], [5.0, 6.0]])
    slip = {"wheel": "right", "t0": 1.0, "t1": 2.0}
    np.testing.assert_array_equal(apply_slip(u, 0.99, slip), u)
    np.testing.assert_array_equal(apply_slip(u, 1.0, slip), [[0.0, 4.0], [0.0, 6.0]])
    np.testing.assert_array_equal(apply_slip(u, 2.0, slip), u)
    both = [slip, {"wheel": "left", "t0": 1.5, "t1": 3.0}]
    np.testing.assert_array_equal(apply_slip(u, 1.7, both), 0.0)
    np.testing.assert_array_equal(u, [[3.0, 4.0], [5.0, 6.0]])  # input untouched
    with pytest.raises(ValueError, match="wheel"):
        apply_slip(u, 0.0, {"wheel": "front", "t0": 0, "t1": 1})


def test_kinematic_slip_leaves_only_the_other_wheel():
    d = kinematics(np.zeros((1, 3)), apply_slip(np.array([[10.0, 10.0]]), 0.5, {"wheel": "right", "t0": 0, "t1": 1}), P)
    np.testing.assert_allclose(d[0], [P.wheel_radius / 2 * 10, 0.0, -P.wheel_radius / P.width * 10])


class _Robot:
    kind = "diff-drive"
    mass = 3.0
    wheel_radius = 0.05
    width = 0.3
    theta0 = 1.0


class _Scenario:
    start = (2.0, 3.0)
    robot = _Robot()


def test_model_entries_bind_the_scenario_robot():
    kin = MODELS["dd-kinematic"].for_scenario(_Scenario())
    dyn = MODELS["dd-dynamic"].for_scenario(_Scenario())
    assert kin.params == DiffDriveParams(3.0, 0.05, 0.3, "paper") == dyn.params
    np.testing.assert_array_equal(kin.initial_state(_Scenario()), [2.0, 3.0, 1.0])
    np.testing.assert_array_equal(dyn.initial_state(_Scenario()), [2.0, 3.0, 1.0, 0.0, 0.0])
    s = np.array([[0.0, 0.0, math.pi / 2, 2.0, 0.1]])
    np.testing.assert_allclose(dyn.velocity(s), [[0.0, 2.0]], atol=1e-12)
    np.testing.assert_allclose(dyn.heading(s), [math.pi / 2])
    assert len(dyn.state_names) == 5 and dyn.control_names == ("T_R", "T_L")
    assert kin.velocity(s[:, :3]) is None
