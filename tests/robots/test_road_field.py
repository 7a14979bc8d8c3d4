"""The analytic road field (docs/controllers.md, paper Fig. 13/20)."""

import math

import numpy as np
import pytest

from hpfviz.field.analytic import Reference, RoadField, field_for


def test_guidance_is_minus_gradient_of_its_potential():
    f = RoadField(U=1.5, k=0.7, y_ref=0.4)
    rng = np.random.default_rng(0)
    p = rng.uniform(-3, 3, size=(40, 2))
    h = 1e-6
    gx = -(f.potential_at(p + [h, 0]) - f.potential_at(p - [h, 0])) / (2 * h)
    gy = -(f.potential_at(p + [0, h]) - f.potential_at(p - [0, h])) / (2 * h)
    np.testing.assert_allclose(f.guidance(p), np.column_stack([gx, gy]), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(f.guidance(np.array([[5.0, 0.4]])), [[1.5, 0.0]])
    u = f.guidance(p, unit=True)
    np.testing.assert_allclose(np.hypot(u[:, 0], u[:, 1]), 1.0)


def test_trace_is_the_exact_streamline():
    f = RoadField(U=1.0, k=1.0, y_ref=0.0)
    path = f.trace((0.0, 1.0), length=5.0, n=501)
    # streamline: dy/dx = g_y / g_x = -k y
    slope = np.gradient(path[:, 1], path[:, 0], edge_order=2)
    np.testing.assert_allclose(slope, -path[:, 1], rtol=1e-4)
    np.testing.assert_allclose(path[-1], [5.0, math.exp(-5.0)])


@pytest.mark.parametrize("kind, t, expected", [
    ("constant", 5.0, 1.0), ("step", 1.9, 1.0), ("step", 2.0, 1.5), ("pulse", 2.5, 1.5), ("pulse", 7.0, 1.0),
    ("square", 2.0 + 12.0, 1.5), ("square", 2.0 + 17.0, 1.0), ("sine", 2.0 + 2.5, 1.5), ("sine", 1.0, 1.0),
])
def test_reference_shapes(kind, t, expected):
    ref = Reference(kind, y0=1.0, amplitude=0.5, t0=2.0, width=4.0, period=10.0)
    assert float(ref(t)) == pytest.approx(expected)


def test_time_varying_centre_line_moves_the_guidance():
    f = RoadField(y_ref={"kind": "step", "y0": 0.0, "amplitude": 1.0, "t0": 1.0})
    p = np.array([[0.0, 0.0]])
    assert f.guidance(p, t=0.0)[0, 1] == 0.0
    assert f.guidance(p, t=2.0)[0, 1] == pytest.approx(1.0)
    assert f.goal is None and f.to_json()["y_ref"]["kind"] == "step"


def test_bad_reference_is_rejected():
    with pytest.raises(ValueError, match="accepted"):
        Reference("triangle")


class _Spec:
    kind = "road"
    U = 2.0
    k = 0.5

    class y_ref:
        kind = "sine"
        y0 = 3.0
        amplitude = 1.0
        t0 = 0.0
        width = 10.0
        period = 20.0


def test_field_for_reads_a_duck_typed_scenario():
    class Sc:
        class field:
            analytic = _Spec()

    f = field_for(Sc())
    assert isinstance(f, RoadField) and f.U == 2.0 and f.k == 0.5
    assert f.centre(5.0) == pytest.approx(4.0)

    class Grid:
        class field:
            analytic = None

    assert field_for(Grid()) is None


def test_road_metrics_on_a_known_response():
    """e(t) = -exp(-t/2) cos(2 t) about y_ref = 3 (a 1 m step from below): the overshoot is the
    first positive peak over the step, Ts the last exit from the 2 cm band."""
    from types import SimpleNamespace

    f = RoadField(y_ref=3.0)
    t = np.linspace(0.0, 20.0, 200001)
    e = -np.exp(-t / 2) * np.cos(2 * t)
    states = np.column_stack([t, 3.0 + e])
    m = f.extra_metrics(SimpleNamespace(t=t, states=states))
    assert m["road_step_m"] == pytest.approx(1.0)
    assert m["road_overshoot"] == pytest.approx(np.max(e), rel=1e-9)
    tp = (np.pi - np.arctan(0.25)) / 2  # first peak: tan 2t = -1/4
    assert m["road_overshoot"] == pytest.approx(np.exp(-tp / 2) * np.cos(np.arctan(0.25)), rel=1e-6)
    outside = np.nonzero(np.abs(e) > 0.02)[0]
    assert m["road_settling_time_s"] == pytest.approx(t[outside[-1]])
    assert 6.0 < m["road_settling_time_s"] < 2 * np.log(50) + 0.01  # the envelope exits 2 cm at 2 ln 50
    assert m["road_final_error_m"] < 1e-4
    # not settled when the run ends outside the band
    short = f.extra_metrics(SimpleNamespace(t=t[:1000], states=states[:1000]))
    assert short["road_settling_time_s"] is None
