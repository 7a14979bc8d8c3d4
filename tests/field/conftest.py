import numpy as np
import pytest

from hpfviz.field import Grid


def room(n=40, h=0.25):
    """A small cluttered room: ``(blocked (n, n), grid, start, goal)``."""
    g = Grid(nx=n, ny=n, resolution=h)
    b = np.zeros((n, n), dtype=bool)
    b[: int(0.7 * n), n // 3] = True  # wall from the bottom
    b[int(0.3 * n):, 2 * n // 3] = True  # wall from the top
    b[n // 2 - 2 : n // 2 + 2, n // 2 - 3 : n // 2 + 1] = True  # a box
    start = ((2.5) * h, (2.5) * h)
    goal = ((n - 2.5) * h, (n - 2.5) * h)
    return b, g, start, goal


@pytest.fixture
def small_room():
    return room()
