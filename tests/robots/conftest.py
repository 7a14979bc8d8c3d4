import numpy as np
import pytest


def _rk4(rhs, x0, T, dt):
    """Fixed-step RK4 of dx/dt = rhs(t, x) from x0 (N, n) over [0, T]; returns (t, x (K, N, n))."""
    n = round(T / dt)
    x = np.array(x0, dtype=float)
    out = [x]
    for i in range(n):
        t = i * dt
        k1 = rhs(t, x)
        k2 = rhs(t + dt / 2, x + dt / 2 * k1)
        k3 = rhs(t + dt / 2, x + dt / 2 * k2)
        k4 = rhs(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return np.arange(n + 1) * dt, np.array(out)


@pytest.fixture
def rk4():
    return _rk4
