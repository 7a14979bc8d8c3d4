import numpy as np
import pytest

from hpfviz.field import Grid, Problem, solve_problem
from hpfviz.field.problem import interior_faces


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


def harmonic(x, y):
    """A harmonic function on the unit square: Re exp(pi (x + i y)) / e^pi."""
    return np.exp(np.pi * (x - 1.0)) * np.cos(np.pi * y)


def harmonic_descent(x, y):
    """-grad of :func:`harmonic`: (x, y) components."""
    e = np.exp(np.pi * (x - 1.0))
    return -np.pi * e * np.cos(np.pi * y), np.pi * e * np.sin(np.pi * y)


def solve_harmonic_square(n, method="direct"):
    """Dirichlet data from :func:`harmonic` on the ring of boundary cells of an n x n unit
    square, solved: ``(problem, V (n, n), SolveInfo, X, Y)`` with X, Y the cell centres."""
    h = 1.0 / n
    grid = Grid(nx=n, ny=n, resolution=h)
    xs, ys = grid.centers()
    X, Y = np.meshgrid(xs, ys)
    domain = np.ones((n, n), dtype=bool)
    fixed = np.zeros((n, n), dtype=bool)
    fixed[0, :] = fixed[-1, :] = fixed[:, 0] = fixed[:, -1] = True
    fx, fy = interior_faces(domain)
    prob = Problem(grid=grid, domain=domain, fixed=fixed, values=harmonic(X, Y), cx=fx * 1.0, cy=fy * 1.0)
    V, info = solve_problem(prob, method=method, tol=1e-13)
    return prob, V, info, X, Y


@pytest.fixture
def harmonic_square():
    """The manufactured harmonic problem: ``(solve(n, method), exact, exact_descent)``."""
    return solve_harmonic_square, harmonic, harmonic_descent
