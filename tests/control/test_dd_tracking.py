"""Paper Fig. 20 on the ``paper-tracking`` preset: eq. 16 follows a moving centre line, a unit
square pulse and a sinusoid (claims, not exact numbers)."""

import numpy as np
import pytest

from hpfviz.field.analytic import ROAD_BAND_M, field_for
from hpfviz.scenario import load_scenario
from hpfviz.sim import simulate

DT = 0.04


def track(kind):
    sc = load_scenario("paper-tracking").model_copy(deep=True)
    sc.field.analytic.y_ref.kind = kind
    run = simulate(sc, "dd-joint", duration=60.0, dt=DT, record_every=5)
    ref = sc.field.analytic.y_ref
    return run, field_for(sc), ref


@pytest.fixture(scope="module")
def pulse():
    return track("pulse")


@pytest.fixture(scope="module")
def sine():
    return track("sine")


def test_follows_the_square_pulse_up_and_back(pulse):
    run, field, ref = pulse
    e = np.abs(field.lateral_error(run.t, run.states[:, 1]))
    t_up, t_down = ref.t0, ref.t0 + ref.width
    assert np.abs(run.states[run.t < t_up, 1] - ref.y0).max() < 1e-9  # on the line before the pulse
    # within 10 s of each edge the robot is within 10 % of the unit step, and it ends settled
    assert e[(run.t > t_up + 10) & (run.t < t_down)].max() < 0.1 * abs(ref.amplitude)
    assert e[run.t > t_down + 10].max() < 0.1 * abs(ref.amplitude)
    assert e[-1] < ROAD_BAND_M
    # it really went up: the pulse is not tracked by sitting still
    assert run.states[(run.t > t_up + 10) & (run.t < t_down), 1].min() > ref.y0 + 0.9 * ref.amplitude


def test_follows_the_sine(sine):
    run, field, ref = sine
    late = run.t > ref.t0 + ref.period  # after the first period
    y, yr = run.states[late, 1] - ref.y0, field.y_ref(run.t[late]) - ref.y0
    assert np.corrcoef(y, yr)[0, 1] > 0.9
    assert 0.8 < y.std() / yr.std() < 1.25  # neither flattened nor amplified
    assert run.metrics["road_rms_error_late_m"] < 0.3 * abs(ref.amplitude)
