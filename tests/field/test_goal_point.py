"""Off-centre goal points: the guidance leads to the goal *point*, not just into its cell.

The goal cells are V = 0 sinks with zero descent; a goal point off the cell centre used to be
missed by up to half a cell.  :func:`hpfviz.field.guidance.goal_guidance` points the guidance
at the goal point inside its cell, tapering to 0 there, continuously.
"""

import numpy as np
import pytest

from hpfviz.field import Grid, solve


def empty(n=24, h=0.25, offset=(0.3, -0.2)):
    g = Grid(nx=n, ny=n, resolution=h)
    b = np.zeros((n, n), dtype=bool)
    b[n // 2, 3 : n - 6] = True  # a wall, so the field is not symmetric
    gi = n - 4
    goal = ((gi + 0.5 + offset[0]) * h, (gi + 0.5 + offset[1]) * h)
    return solve(b, g, (2.5 * h, 2.5 * h), goal, goal_point=True)


def flow(field, x, dt=0.02, steps=4000):
    """Euler integration of x' = -grad V / |grad V|_ref (raw guidance, normalised by its
    magnitude at the start so the step is a fraction of a cell)."""
    x = np.array(x, dtype=float)[None, :]
    s = np.linalg.norm(field.guidance(x))
    for _ in range(steps):
        x = x + dt * field.grid.resolution * field.guidance(x) / s
    return x[0]


@pytest.mark.parametrize("offset", [(0.3, -0.2), (-0.45, 0.45), (0.0, 0.0), (0.2, 0.35)])
def test_flow_ends_at_goal_point(offset):
    f = empty(offset=offset)
    h = f.grid.resolution
    for start in ((f.goal[0] - 2.3 * h, f.goal[1] - 1.1 * h), (f.goal[0] + 1.2 * h, f.goal[1] + 0.9 * h)):
        end = flow(f, start)
        assert np.linalg.norm(end - np.asarray(f.goal)) < 0.05 * h


def test_guidance_vanishes_at_goal_and_points_at_it():
    f = empty()
    h = f.grid.resolution
    assert np.allclose(f.guidance(np.array([f.goal])), 0.0, atol=1e-12)
    ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.asarray(f.goal) + 0.1 * h * np.column_stack([np.cos(ang), np.sin(ang)])
    g = f.guidance(ring)
    assert np.all(np.sum(g * (np.asarray(f.goal) - ring), axis=1) > 0)


def test_guidance_continuous_across_goal_cell():
    f = empty()
    h = f.grid.resolution
    t = np.linspace(-2 * h, 2 * h, 4001)
    for d in ((1.0, 0.0), (0.0, 1.0), (0.6, 0.8)):
        pts = np.asarray(f.goal) + t[:, None] * np.asarray(d)
        g = f.guidance(pts)
        jump = np.abs(np.diff(g, axis=0)).max()
        scale = np.abs(g).max()
        assert jump < 0.01 * scale  # steps of 1e-3 h: no jumps
