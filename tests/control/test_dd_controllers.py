"""Differential-drive controllers against closed-form closed loops on a straight field.

On the road field with k = 0 the guidance is uniform, u_g = K U (1, 0), arg(u_g) = 0, so the
heading error is theta itself and every closed loop reduces to a small linear (or, for eq. 16,
a 3-state) ODE with a known solution.  Because each torque law inverts B of eq. 12 exactly, the
closed loop must not depend on r, W, M or the inertia model (only the torques do).
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from hpfviz.control import get_controller, make_controller
from hpfviz.control.dd_kinematic import DDKinematic
from hpfviz.errors import UserError
from hpfviz.scenario import load_scenario
from hpfviz.sim import simulate

TH0 = 0.8
T_END = 2.0
DT = 0.02


def straight(inertia="paper", mass=1.0, r=0.08, W=0.4):
    sc = load_scenario("paper-road").model_copy(deep=True)
    sc.field.analytic.k = 0.0
    sc.robot.theta0 = TH0
    sc.robot.inertia = inertia
    sc.robot.mass, sc.robot.wheel_radius, sc.robot.width = mass, r, W
    return sc


def heading_linear(stiff, damp, t):
    """theta(t) of theta'' + damp theta' + stiff theta = 0 from (TH0, 0)."""
    A = np.array([[0.0, 1.0], [-stiff, -damp]])
    return np.array([(expm(A * ti) @ [TH0, 0.0])[0] for ti in t])


def test_registered_names_and_equations():
    for name, eq, model in [("dd-kinematic", "eq. 7, 10", "dd-kinematic"), ("dd-linear", "eq. 13", "dd-dynamic"),
                            ("dd-direction", "eq. 15", "dd-dynamic"), ("dd-joint", "eq. 16", "dd-dynamic"),
                            ("dd-undamped", "Fig. 15", "dd-dynamic")]:
        cls = get_controller(name)
        assert cls.robot == "diff-drive" and cls.model == model and cls.equation.startswith(eq)


def test_bad_parameters_are_user_errors():
    with pytest.raises(UserError, match="Kd"):
        make_controller("dd-joint", {"Kd": -1})
    with pytest.raises(UserError, match="k_theta"):
        make_controller("dd-linear", {"k_theta": 1.0})  # (13) has no k_theta: listed as unknown


def test_kinematic_heading_decays_exponentially():
    """eq. 7 with the sign fix: theta' = -k_theta theta, speed |u_g| = K U."""
    run = simulate(straight(), "dd-kinematic", {"k_theta": 1.5, "K": 2.0}, duration=T_END, dt=DT)
    np.testing.assert_allclose(run.states[:, 2], TH0 * np.exp(-1.5 * run.t), atol=1e-8)
    vw = run.controls @ np.array(DDKinematic().robot_params.A()).T  # A(omega_R, omega_L) = (v, w)
    np.testing.assert_allclose(vw[:, 0], 2.0, atol=1e-12)


def test_literal_sign_of_eq7_is_unstable():
    """As printed, w = +(theta - arg) drives the heading away from the guidance (docs/controllers.md)."""

    class Literal(DDKinematic):
        def command(self, state, ug):
            out = super().command(state, ug)
            out[:, 1] *= -1.0
            return out

    run = simulate(straight(), Literal({"k_theta": 1.0}), duration=T_END, dt=DT)
    assert abs(run.states[-1, 2]) > 2.5 * TH0  # grows like exp(t) until it wraps


@pytest.mark.parametrize("inertia, dims", [("paper", (1.0, 0.08, 0.4)), ("physical", (3.0, 0.05, 0.6))])
@pytest.mark.parametrize("name, params, stiff", [
    ("dd-linear", {"Kp": 1.0, "Kd": 2.0}, 1.0),                       # eq. 13: stiffness Kp
    ("dd-direction", {"Kp": 1.0, "Kd": 2.0, "k_theta": 1.5}, 3.0),    # eq. 15: stiffness Kd k_theta
])
def test_torque_laws_match_the_linear_closed_loop(inertia, dims, name, params, stiff):
    run = simulate(straight(inertia, *dims), name, params, duration=T_END, dt=DT)
    Kp, Kd = params["Kp"], params["Kd"]
    np.testing.assert_allclose(run.states[:, 2], heading_linear(stiff, Kd, run.t), atol=1e-7)
    v = Kp * 2.0 / Kd * (1 - np.exp(-Kd * run.t))  # dv/dt = Kp K U - Kd v, K = 2, U = 1
    np.testing.assert_allclose(run.states[:, 3], v, atol=1e-7)


def test_joint_law_matches_its_reduced_ode_and_is_model_independent():
    """eq. 16 on the straight field: v' = Kp K U cos(theta) - Kd v, w' = -Kd (w + k_theta theta)."""
    Kp, Kd, kt = 1.0, 2.0, 1.5
    ref = solve_ivp(lambda t, y: [y[1], -Kd * (y[1] + kt * y[0]), Kp * 2.0 * math.cos(y[0]) - Kd * y[2]],
                    (0, T_END), [TH0, 0.0, 0.0], rtol=1e-11, atol=1e-12, dense_output=True)
    runs = [simulate(straight(*m), "dd-joint", {"Kp": Kp, "Kd": Kd, "k_theta": kt}, duration=T_END, dt=DT)
            for m in (("paper", 1.0, 0.08, 0.4), ("physical", 3.0, 0.05, 0.6))]
    for run in runs:
        y = ref.sol(run.t)
        np.testing.assert_allclose(run.states[:, 2], y[0], atol=1e-7)
        np.testing.assert_allclose(run.states[:, 3], y[2], atol=1e-7)
    np.testing.assert_allclose(runs[0].states, runs[1].states, atol=1e-10)
    assert not np.allclose(runs[0].controls, runs[1].controls)  # only the torques differ


def test_eq13_equals_eq15_when_Kp_equals_Kd_k_theta():
    """docs/controllers.md: (13) and (15) coincide at Kp = Kd k_theta, on the full road field too."""
    sc = load_scenario("paper-road")
    a = simulate(sc, "dd-linear", {"Kp": 2.0, "Kd": 2.0}, duration=6.0, dt=0.02)
    b = simulate(sc, "dd-direction", {"Kp": 2.0, "Kd": 2.0, "k_theta": 1.0}, duration=6.0, dt=0.02)
    np.testing.assert_allclose(a.states, b.states, atol=1e-9)
