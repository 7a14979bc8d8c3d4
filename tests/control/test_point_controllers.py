"""Controller protocol, registry errors, guidance scaling and the point-mass laws (analytic checks)."""

import numpy as np
import pytest

from hpfviz.control import (
    ControllerParams,
    controller_names,
    get_controller,
    make_controller,
    param_specs,
    scaled_guidance,
)
from hpfviz.control.nadf import nadf_damping
from hpfviz.errors import UserError
from hpfviz.robots import MODELS


class LinearField:
    """V = 1 - x / 10 on a 10 m strip: -grad V = (0.1, 0) [1/m] everywhere."""

    goal = (9.0, 5.0)

    def guidance(self, points, t=None, unit=False):
        p = np.atleast_2d(points)
        g = np.tile([0.1, 0.0], (len(p), 1))
        return g / 0.1 if unit else g


def test_point_controllers_registered():
    names = controller_names()
    for n in ("kinematic", "linear-damping", "nadf", "sliding-mode"):
        assert n in names
        cls = get_controller(n)
        assert cls.robot == "point" and cls.equation and cls.model in MODELS


def test_unknown_controller_lists_accepted():
    with pytest.raises(UserError, match="accepted: .*nadf"):
        get_controller("nope")


def test_bad_parameter_names_range():
    with pytest.raises(UserError, match=r"Bd=-1.*0 < Bd <= 10000"):
        make_controller("nadf", {"Bd": -1})
    with pytest.raises(UserError, match=r"unknown parameter 'X'.*Bd"):
        make_controller("nadf", {"X": 1})
    with pytest.raises(UserError, match="scaling"):
        make_controller("nadf", {"scaling": "log"})
    with pytest.raises(UserError, match="K"):
        make_controller("kinematic", {"K": float("inf")})


def test_param_specs_document_every_parameter():
    specs = {s["name"]: s for s in param_specs(get_controller("sliding-mode"))}
    assert set(specs) == {"scaling", "K", "a", "lam", "U0", "phi"}
    assert all(s["description"] for s in specs.values())


def test_raw_and_unit_scaling():
    f = LinearField()
    pts = np.array([[1.0, 5.0], [8.75, 5.0], [9.0, 5.0]])
    raw = scaled_guidance(f, pts, None, ControllerParams(scaling="raw", K=3.0), goal=f.goal)
    np.testing.assert_allclose(raw, [[0.3, 0.0]] * 3)
    unit = scaled_guidance(f, pts, None, ControllerParams(scaling="unit", a=0.2), goal=f.goal)
    # a * min(1, d / 0.5 m): full far away, half at 0.25 m, zero at the goal
    np.testing.assert_allclose(unit, [[0.2, 0.0], [0.1, 0.0], [0.0, 0.0]])


def test_nadf_damps_only_opposing_and_across_velocity():
    ug = np.array([[1.0, 0.0]] * 4)
    v = np.array([[2.0, 0.0], [-2.0, 0.0], [0.0, 3.0], [0.0, 0.0]])
    ud = nadf_damping(v, ug, b_along=2.0, b_across=5.0, b_zero=7.0)
    np.testing.assert_allclose(ud, [[0, 0], [4.0, 0], [0, -15.0], [0, 0]], atol=1e-15)
    # zero guidance: full damping
    np.testing.assert_allclose(nadf_damping(v[:1], np.zeros((1, 2)), 2.0, 5.0, 7.0), [[-14.0, 0.0]])


def test_nadf_phi_one_is_linear_damping():
    rng = np.random.default_rng(3)
    state = rng.normal(size=(50, 4))
    ug = rng.normal(size=(50, 2))
    a = make_controller("nadf", {"Bd": 1.7, "phi": "one"})(0.0, state, ug)
    b = make_controller("linear-damping", {"B": 1.7})(0.0, state, ug)
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_nadf_dissipates():
    # passivity of the law itself: the damping force never does positive work
    rng = np.random.default_rng(4)
    v, ug = rng.normal(size=(1000, 2)), rng.normal(size=(1000, 2))
    ud = nadf_damping(v, ug, 2.5, 2.5, 2.5)
    assert np.all(np.einsum("ij,ij->i", ud, v) <= 1e-12)


def test_sliding_mode_relay_and_boundary_layer():
    state = np.array([[0, 0, 1.0, -1.0], [0, 0, 0.01, 0.0]])
    ug = np.zeros((2, 2))
    relay = make_controller("sliding-mode", {"U0": 3.0, "phi": 0.0})(0.0, state, ug)
    np.testing.assert_allclose(relay, [[-3, 3], [-3, 0]])
    bl = make_controller("sliding-mode", {"U0": 3.0, "phi": 0.1})(0.0, state, ug)
    np.testing.assert_allclose(bl, [[-3, 3], [-0.3, 0]])


def test_point_mass_dynamics_divides_by_mass():
    class Sc:
        start = (1.0, 2.0)

        class robot:
            kind = "point"
            mass = 4.0

    m = MODELS["point-dynamic"].for_scenario(Sc)
    x0 = m.initial_state(Sc)
    np.testing.assert_allclose(x0, [1, 2, 0, 0])
    d = m.rhs(np.array([[1.0, 2.0, 0.5, -0.5]]), np.array([[8.0, -4.0]]))
    np.testing.assert_allclose(d, [[0.5, -0.5, 2.0, -1.0]])
