"""The re-plan's bookkeeping around the solve: the compiled passes equal the array expressions they
stand for (bit for bit), and the one flood fill a re-plan shares is the domain ``build_problem``
floods and the region ``goal_reachable`` tests."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from hpfviz.field.deferred import grown
from hpfviz.field.engine import flux_stats, solve
from hpfviz.field.grid import Grid, disk_cells
from hpfviz.field.guidance import FieldStats, LazyStats, replace_stats
from hpfviz.field.linear import _warm_guess
from hpfviz.field.problem import build_problem, interior_faces, reachable
from hpfviz.field.replan import Replanner, goal_domain, goal_reachable, plan_mask, terminal_cells
from hpfviz.field.sampling import (
    _push_out_box,
    all_finite,
    build_faces,
    cells_of,
    centre_values,
    centre_values_min,
    face_differences,
    face_flux,
    rest_point,
)


def labelled_reachable(free: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """The components of ``free`` (4-connected) holding a free seed, by labelling every component."""
    labels, _ = ndimage.label(free)
    ids = np.unique(labels[seeds & free])
    ids = ids[ids > 0]
    return np.isin(labels, ids) if ids.size else np.zeros_like(free)


def random_mask(rng: np.random.Generator, ny: int, nx: int) -> np.ndarray:
    """Random blocked cells plus random straight walls: many components and dead ends."""
    m = rng.random((ny, nx)) < rng.uniform(0.2, 0.6)
    for _ in range(int(rng.integers(0, 4))):
        j, i = int(rng.integers(0, ny)), int(rng.integers(0, nx))
        if rng.random() < 0.5:
            m[j, i:] = True
        else:
            m[j:, i] = True
    return m


@given(st.integers(0, 2**32 - 1), st.integers(1, 40), st.integers(1, 40))
@settings(max_examples=300, deadline=None)
@example(0, 1, 1)
@example(1, 1, 37)
@example(2, 37, 1)
def test_flood_fill_equals_the_labelled_components(seed, ny, nx):
    rng = np.random.default_rng(seed)
    free = ~random_mask(rng, ny, nx)
    seeds = rng.random((ny, nx)) < rng.uniform(0.0, 0.1)
    before = free.copy()
    got = reachable(free, seeds)
    assert got.dtype == bool and got.shape == free.shape
    np.testing.assert_array_equal(free, before)  # the fill works on a copy
    np.testing.assert_array_equal(got, labelled_reachable(free, seeds))


def test_flood_fill_of_a_spiral_and_of_a_full_grid():
    # a spiral corridor: every run is reached through one turn after another
    n = 41
    wall = np.zeros((n, n), dtype=bool)
    for k in range(0, n // 2, 2):
        wall[k, k:n - k] = wall[n - 1 - k, k:n - k] = True
        wall[k:n - k, k] = wall[k:n - k, n - 1 - k] = True
        wall[k + 1, k] = False  # the way into the next ring
        if k + 2 < n // 2:
            wall[k + 2, k + 1] = True
    free = ~wall
    seeds = np.zeros_like(free)
    seeds[n // 2, n // 2] = True
    np.testing.assert_array_equal(reachable(free, seeds), labelled_reachable(free, seeds))
    full = np.ones((64, 64), dtype=bool)
    assert reachable(full, np.eye(64, dtype=bool)).all()
    assert not reachable(full, np.zeros_like(full)).any()
    assert not reachable(~full, full).any()


def old_goal_reachable(mask, grid, start, goal, radius) -> bool:
    free = ~mask
    seeds = terminal_cells(grid, goal, radius) & free
    if not seeds.any():
        return False
    return bool((labelled_reachable(free, seeds) & terminal_cells(grid, start, radius)).any())


@given(st.integers(0, 2**32 - 1), st.sampled_from([0.05, 0.12, 0.3]))
@settings(max_examples=150, deadline=None)
@example(7, 0.05)
def test_the_shared_flood_is_the_solves_domain_and_the_reachability_test(seed, radius):
    rng = np.random.default_rng(seed)
    n = 24
    grid = Grid(nx=n, ny=n, resolution=0.1)
    blocked = random_mask(rng, n, n)
    start = tuple(float(v) for v in rng.uniform(0.05, 2.35, 2))
    goal = tuple(float(v) for v in rng.uniform(0.05, 2.35, 2))
    mask = plan_mask(blocked, grid, start, goal, radius)
    ok = old_goal_reachable(mask, grid, start, goal, radius)
    assert goal_reachable(mask, grid, start, goal, radius) == ok
    domain = goal_domain(mask, grid, start, goal, radius)
    assert (domain is not None) == ok
    if domain is None:
        return
    # build_problem's domain: the free cells 4-connected to its goal disk
    np.testing.assert_array_equal(domain, labelled_reachable(~mask, disk_cells(grid, goal, radius) & ~mask))
    try:
        plain = build_problem(mask, grid, start, goal, terminal_radius=radius, start_stencil=True)
    except Exception as exc:  # the start overlaps the goal: the same error with the domain given
        with pytest.raises(type(exc)):
            build_problem(mask, grid, start, goal, terminal_radius=radius, start_stencil=True, domain=domain)
        return
    shared = build_problem(mask, grid, start, goal, terminal_radius=radius, start_stencil=True, domain=domain)
    for a, b in zip(plain, shared, strict=True):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
    for name in ("domain", "fixed", "values", "cx", "cy"):
        np.testing.assert_array_equal(getattr(plain[0], name), getattr(shared[0], name))


def test_a_goal_disk_apart_from_the_goals_other_terminal_cells():
    """On a mask whose goal terminal cells are not cleared (:func:`plan_mask` clears them), the
    goal's stencil cells can lie in another component than its disk: then the flood from the disk
    is not the reachability region, and the test floods again from all of them."""
    n = 12
    grid = Grid(nx=n, ny=n, resolution=0.1)
    goal = (0.6, 0.6)  # a cell corner: its stencil is the 4 cells around it, its disk (r = h/2) one of them
    radius = 0.05
    jj, ii = np.mgrid[:n, :n]
    mask = jj + ii == 11  # an anti-diagonal wall: 4-connected paths cannot cross it
    t_goal = terminal_cells(grid, goal, radius) & ~mask
    disk = disk_cells(grid, goal, radius) & ~mask
    assert t_goal.sum() == 2 and disk.sum() == 1
    dom = labelled_reachable(~mask, disk)
    assert not dom[t_goal].all()  # the case this test is for
    for start in ((0.15, 0.15), (1.05, 1.05)):  # on either side of the wall
        ok = old_goal_reachable(mask, grid, start, goal, radius)
        assert ok
        assert goal_reachable(mask, grid, start, goal, radius)
        np.testing.assert_array_equal(goal_domain(mask, grid, start, goal, radius), dom)


def test_unit_faces_equal_the_interior_face_masks():
    rng = np.random.default_rng(3)
    grid = Grid(nx=30, ny=20, resolution=0.1)
    blocked = rng.random((20, 30)) < 0.3
    blocked[0, 0] = blocked[-1, -1] = False
    prob, _, _ = build_problem(blocked, grid, (0.05, 0.05), (2.95, 1.95), bc="dirichlet")
    fx, fy = interior_faces(prob.domain)
    np.testing.assert_array_equal(prob.cx, fx.astype(float))
    np.testing.assert_array_equal(prob.cy, fy.astype(float))


@pytest.mark.parametrize("bc", ["neumann", "dirichlet"])
def test_the_warm_guess_equals_the_filled_potential_on_the_unknowns(bc):
    """The multigrid reads its initial guess on the unknown cells only: there it is the previous
    potential, and where that is not finite the mean of its finite values (Neumann) or 1."""
    rng = np.random.default_rng(5)
    grid = Grid(nx=32, ny=32, resolution=0.1)
    blocked = rng.random((32, 32)) < 0.25
    blocked[0, :] = blocked[:, -1] = False  # a corridor from the start to the goal
    prob, _, _ = build_problem(blocked, grid, (0.05, 0.05), (3.15, 3.15), bc=bc)
    V = rng.random((32, 32))
    V[rng.random((32, 32)) < 0.2] = np.nan
    V[3, 4] = np.inf
    fill = 1.0 if bc == "dirichlet" else None
    got = _warm_guess(V, prob, fill)
    want = np.where(np.isfinite(V), V, 1.0 if bc == "dirichlet" else float(np.nanmean(V)))
    u = prob.unknown
    assert u.any() and (u & ~np.isfinite(V)).any()
    np.testing.assert_array_equal(got[u], want[u])
    finite = np.where(np.isfinite(V), V, 0.5)
    np.testing.assert_array_equal(_warm_guess(finite, prob, fill)[u], finite[u])


def test_a_replan_equals_a_solve_of_its_mask():
    """The re-planner's field (its flood shared with the solve) is the field the engine solves
    for the same mask, start and warm start."""
    n = 48
    grid = Grid(nx=n, ny=n, resolution=0.1)
    goal = (4.25, 4.25)
    blocked = np.zeros((n, n), dtype=bool)
    blocked[10:40, 20] = True
    first = solve(plan_mask(blocked, grid, (0.55, 0.55), goal, 0.1), grid, (0.55, 0.55), goal, terminal_radius=0.1)
    rp = Replanner(first, mask=blocked)
    blocked2 = blocked.copy()
    blocked2[30, 5:20] = True
    start = (0.95, 0.75)
    got = rp.resolve(blocked2, start).field
    assert got is not None
    want = solve(plan_mask(blocked2, grid, start, goal, 0.1), grid, start, goal, terminal_radius=0.1, warm=first)
    for name in ("potential", "faces", "descent", "free", "start_cells", "goal_cells"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    assert got.stats == want.stats


@given(st.integers(0, 2**32 - 1), st.integers(1, 30), st.integers(1, 30), st.integers(0, 4))
@settings(max_examples=300, deadline=None)
@example(0, 1, 1, 3)
def test_grown_equals_the_maximum_filter(seed, ny, nx, r):
    rng = np.random.default_rng(seed)
    D = rng.random((ny, nx)) < rng.uniform(0.0, 0.4)
    want = ndimage.maximum_filter(D, size=2 * r + 1, mode="constant", cval=False)
    np.testing.assert_array_equal(grown(D, r), want)


def test_cells_of_a_mask_equal_nonzero():
    rng = np.random.default_rng(2)
    for p in (0.0, 0.001, 0.01, 0.5):  # none, a few, more than the first scan's room
        m = rng.random((50, 70)) < p
        got = cells_of(m)
        want = np.nonzero(m)
        for a, b in zip(got, want, strict=True):
            assert a.dtype == np.int64
            np.testing.assert_array_equal(a, b)


def test_all_finite():
    a = np.zeros((5, 4, 6))
    assert all_finite(a)
    for bad in (np.nan, np.inf, -np.inf):
        b = a.copy()
        b[4, 3, 5] = bad
        assert not all_finite(b)
        assert not all_finite(b[::-1])  # a strided view


def argwhere_rest_point(rt, h, goal):
    kink = np.argwhere(rt[..., 4] >= 0.0)
    if not len(kink):
        return float(goal[0]), float(goal[1])
    j, i = kink[0]
    return float((i + rt[j, i, 4]) * h), float((j + rt[j, i, 5]) * h)


def test_rest_point_is_the_first_kinked_cell():
    rng = np.random.default_rng(4)
    rt = rng.random((9, 11, 6))
    rt[..., 4:] = -1.0
    assert rest_point(rt, 0.1, (0.33, 0.44)) == (0.33, 0.44)
    rt[5, 7, 4:] = (0.3, 0.6)
    rt[6, 2, 4:] = (0.25, 0.75)  # a later one in row-major order
    rt[5, 8, 4] = np.nan
    assert rest_point(rt, 0.1, (0.0, 0.0)) == argwhere_rest_point(rt, 0.1, (0.0, 0.0))


def test_centre_values_and_their_min_in_one_pass(field_solved):
    f = field_solved
    want = centre_values(f.faces)
    inner = f.free & ~f.goal_cells
    got, lo, zeros = centre_values_min(f.faces, f.free, f.goal_cells)
    np.testing.assert_array_equal(got, want)
    mag = np.sqrt(want[..., 0] ** 2 + want[..., 1] ** 2)[inner]
    assert lo == mag.min() and zeros == int(np.count_nonzero(mag == 0.0))
    assert (lo, zeros) == (f.stats.min_descent, f.stats.flat_cells_after)
    none = np.zeros_like(f.free)
    assert centre_values_min(f.faces, none, none)[1:] == (0.0, 1)


def test_lazy_stats_are_computed_once_when_read_and_act_as_field_stats():
    calls = []

    def raw():
        calls.append("raw")
        return 0.5, 1.5, 3

    def descent():
        calls.append("descent")
        return 0.25, 0

    pending = {("min_grad", "median_grad", "flat_cells"): raw, ("min_descent", "flat_cells_after"): descent}
    rest = {"free_cells": 10, "unreachable_cells": 2, "remedy": "relative", "remedy_levels": 1}
    plain = FieldStats(min_grad=0.5, median_grad=1.5, flat_cells=3, flat_cells_after=0, min_descent=0.25, **rest)
    lazy = LazyStats(pending, **rest)
    assert lazy.free_cells == 10 and lazy.remedy == "relative" and not calls  # given fields compute nothing
    kept = replace_stats(lazy, remedy="none", min_descent=1.0, flat_cells_after=7)
    assert not calls and kept.remedy == "none" and isinstance(kept, FieldStats)
    assert (kept.min_descent, kept.flat_cells_after) == (1.0, 7) and not calls  # that group replaced, not computed
    assert lazy.median_grad == 1.5 and lazy.min_grad == 0.5 and lazy.flat_cells == 3 and calls == ["raw"]
    assert lazy.flat_cells_after == 0 and lazy.min_descent == 0.25 and calls == ["raw", "descent"]
    assert lazy == plain and plain == lazy and hash(lazy) == hash(plain) and repr(lazy) == repr(plain)
    assert pickle.loads(pickle.dumps(lazy)) == plain and type(pickle.loads(pickle.dumps(lazy))) is FieldStats
    assert copy.deepcopy(lazy) == plain and dataclasses.asdict(lazy) == dataclasses.asdict(plain)
    assert dataclasses.replace(lazy, remedy="none") == dataclasses.replace(plain, remedy="none")
    assert kept == dataclasses.replace(plain, remedy="none", min_descent=1.0, flat_cells_after=7)
    assert calls == ["raw", "descent", "raw"]  # kept had its own pending raw group
    assert lazy != dataclasses.replace(plain, flat_cells=4)
    with pytest.raises(AttributeError):
        _ = lazy.no_such_field  # type: ignore[attr-defined]


def test_a_fields_descent_is_its_faces_centre_values_when_read(field_solved):
    f = field_solved
    assert "descent" not in f.__dict__  # pending until read
    d = f.descent
    np.testing.assert_array_equal(d, centre_values(f.faces))
    assert f.descent is d  # computed once
    g = pickle.loads(pickle.dumps(f))
    np.testing.assert_array_equal(g.descent, d)
    assert (f.stats.min_descent, f.stats.flat_cells_after) == centre_values_min(f.faces, f.free, f.goal_cells)[1:]
    with pytest.raises(AttributeError):
        _ = f.no_such_field  # type: ignore[attr-defined]


def test_a_fields_lazy_stats_equal_the_flux_stats_of_its_raw_fluxes(field_solved):
    f = field_solved
    p = f.problem
    Fx, Fy = face_flux(f.potential, p.domain, p.cx, p.cy, f.grid.resolution, p.wall_c, p.wall_value)
    mn, med, flat = flux_stats(Fx, Fy, p.domain, f.goal_cells, f.grid.resolution, floor=10.0 * f.info.residual)
    assert (f.stats.min_grad, f.stats.median_grad, f.stats.flat_cells) == (mn, med, flat)
    assert f.stats.free_cells == int(p.domain.sum())
    assert f.stats.unreachable_cells == int((~f.blocked & ~p.domain).sum())


def test_the_sampler_shares_finite_faces_and_copies_others(field_solved):
    from hpfviz.sim.context import GridGuidance

    f = field_solved
    g = GridGuidance(f)
    assert g.d is f.faces  # no copy of finite faces
    faces = f.faces.copy()
    faces[3, 4, 1] = np.nan
    g2 = GridGuidance(dataclasses.replace(f, faces=faces))
    assert g2.d is not faces and g2.d[3, 4, 1] == 0.0 and np.isnan(faces[3, 4, 1])
    np.testing.assert_array_equal(g2.d, np.nan_to_num(faces))


@pytest.fixture
def field_solved():
    n = 40
    grid = Grid(nx=n, ny=n, resolution=0.1)
    blocked = np.zeros((n, n), dtype=bool)
    blocked[5:30, 12] = blocked[20, 12:35] = True
    blocked[34:, 30] = True  # a pocket: flat cells
    return solve(blocked, grid, (0.35, 0.35), (3.65, 3.65), terminal_radius=0.1)


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=200, deadline=None)
@example(0)
def test_faces_pushed_out_around_the_terminals_only_equal_a_full_push_out_after_them(seed):
    """``build_faces`` pushes the cells off the domain out in its first pass and again only around
    the terminal cells after setting their values: a push-out of the whole grid afterwards (from
    the final values everywhere) changes nothing."""
    rng = np.random.default_rng(seed)
    ny, nx = int(rng.integers(2, 25)), int(rng.integers(2, 25))
    dom = rng.random((ny, nx)) < rng.uniform(0.3, 1.0)
    Fx, Fy = rng.normal(size=(ny, nx + 1)), rng.normal(size=(ny + 1, nx))
    src, goal_cells = rng.random((ny, nx)) < 0.1, rng.random((ny, nx)) < 0.05
    goal = (float(rng.uniform(0, nx * 0.1)), float(rng.uniform(0, ny * 0.1)))
    rt = build_faces(Fx, Fy, dom, src, goal_cells, goal, 0.1)
    again = rt.copy()
    _push_out_box(dom, again, 0, ny, 0, nx)
    np.testing.assert_array_equal(again, rt)
    assert np.array_equal(np.signbit(again), np.signbit(rt))
    plain = dom & ~goal_cells & ~src  # ordinary domain cells carry their shared face values
    np.testing.assert_array_equal(rt[plain][:, :4], np.stack([Fx[:, :-1], Fx[:, 1:], Fy[:-1], Fy[1:]], -1)[plain])


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=100, deadline=None)
def test_neumann_face_fluxes_equal_the_differences_over_minus_h(seed):
    """The one-pass Neumann flux is the face difference divided by -h, rounding for rounding
    (signed zeros included)."""
    rng = np.random.default_rng(seed)
    ny, nx = int(rng.integers(1, 30)), int(rng.integers(1, 30))
    V = rng.random((ny, nx))
    dom = rng.random((ny, nx)) < 0.8
    V[~dom] = np.nan
    cx = rng.random((ny, nx + 1)) * (rng.random((ny, nx + 1)) < 0.9)
    cy = rng.random((ny + 1, nx))
    h = float(rng.uniform(0.01, 1.0))
    dx, dy = face_differences(V, dom, cx, cy, 0.0, 1.0)
    Fx, Fy = face_flux(V, dom, cx, cy, h)
    for got, want in ((Fx, dx / -h), (Fy, dy / -h)):
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(np.signbit(got), np.signbit(want))
