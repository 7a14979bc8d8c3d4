"""The belief grid: what a scan marks, soundness against the true rasterised mask (hypothesis on
random layouts), stability in a static world, clearing after a mover has left, diff replay."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hpfviz.field.geometry import Circle, Polygon, Rect, signed_clearance
from hpfviz.field.grid import Grid, rasterize
from hpfviz.sensing import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    Belief,
    LidarSpec,
    LinearMotion,
    Mover,
    WorldGeometry,
    cast,
    replay,
)
from hpfviz.sensing.belief import LAYER_DEPTH, LAYER_HALF_WIDTH

H = 0.05
W = 3.2  # 64 x 64 cells
GRID = Grid.for_world(W, W, H)
CENTRES = np.stack(np.meshgrid(*GRID.centers()), axis=-1)  # (ny, nx, 2)


def drive(world, belief, spec, path, t0=0.0, dt=0.1):
    """Scans along ``path`` (K, 2), heading along the motion; returns the diffs."""
    diffs = []
    for k, p in enumerate(path):
        q = path[min(k + 1, len(path) - 1)]
        heading = math.atan2(q[1] - p[1], q[0] - p[0]) if k + 1 < len(path) else 0.0
        d = belief.update(cast(spec, (p[0], p[1], heading), world, t=t0 + k * dt))
        if d is not None:
            diffs.append(d)
    return diffs


def free_path(shapes, rng, n=40, margin=0.08, width=W):
    """A straight path between two random points well clear of ``shapes``, cut where it would touch one."""
    pts = []
    for _ in range(500):
        q = rng.uniform(0.1, width - 0.1, 2)
        if signed_clearance(q[None], shapes, width, width)[0] > margin:
            pts.append(q)
            if len(pts) == 2:
                break
    if len(pts) < 2:
        return np.zeros((0, 2))
    path = pts[0] + (pts[1] - pts[0]) * np.linspace(0, 1, n)[:, None]
    ok = signed_clearance(path, shapes, width, width) > 0.02
    return path[: np.argmin(ok)] if not ok.all() else path


def random_layout(rng, kinds=("rect", "circle"), n=(2, 6), min_size=2 * H):
    shapes = []
    for _ in range(rng.integers(*n)):
        x, y = rng.uniform(0.3, W - 0.3, 2)
        k = kinds[rng.integers(len(kinds))]
        if k == "rect":
            shapes.append(Rect(x, y, *rng.uniform(min_size, 0.8, 2)))
        elif k == "circle":
            shapes.append(Circle(x, y, rng.uniform(min_size, 0.5)))
        else:
            m = rng.integers(3, 7)
            ang = np.sort(rng.uniform(0, 2 * np.pi, m))
            rad = rng.uniform(min_size, 0.5, m)
            shapes.append(Polygon(tuple((x + r * np.cos(a), y + r * np.sin(a)) for a, r in zip(ang, rad, strict=True))))
    return shapes


# ---------------------------------------------------------------------------------- one scan
def test_empty_world_marks_free_up_to_range_and_nothing_occupied():
    b = Belief(GRID)
    d = b.update(cast(LidarSpec(range=1.0, rays=360), (1.6, 1.6, 0.0), WorldGeometry(W, W)))
    s = b.state
    assert not (s == OCCUPIED).any()
    dist = np.hypot(CENTRES[..., 0] - 1.6, CENTRES[..., 1] - 1.6)
    assert (s[dist < 0.7] == FREE).all()  # rays 1 degree apart cross every cell this close
    assert (s[dist > 1.0 + H] == UNKNOWN).all()
    assert d is not None and len(d) == int((s == FREE).sum())
    assert b.discovered_cells == len(d) and b.unknown_cells == s.size - len(d)


def test_wall_returns_mark_nothing():
    b = Belief(GRID)
    b.update(cast(LidarSpec(range=10.0, rays=720), (0.5, 1.0, 0.0), WorldGeometry(W, W)))
    assert not (b.state == OCCUPIED).any()
    assert (b.state[:, 0] == FREE).all() and (b.state[:, -1] == FREE).all()  # the cells along the walls


def test_a_face_blocks_its_first_layer_exactly():
    # a thick wall, floor to ceiling (no corners in view: corners are where the layer rule may
    # overreach), whose face x = 2.012 lies inside a column of cells (centres 1.975, 2.025)
    box = Rect(2.012, -0.1, 0.6, W + 0.2)
    b = Belief(GRID)
    b.update(cast(LidarSpec(range=3.0, rays=720), (1.0, 1.6, 0.0), WorldGeometry(W, W, (box,))))
    occ = b.state == OCCUPIED
    true = rasterize([box], GRID)
    assert not (occ & ~true).any()
    # the first blocked column (centres x = 2.025) is occupied where the robot faces it
    rows = np.flatnonzero(np.abs(GRID.centers()[1] - 1.6) < 0.3)
    assert occ[rows, 40].all() and not occ[rows, 39].any()


def test_thin_obstacle_never_vanishes():
    # 1 cm thick, between two columns of centres: the true mask keeps one cell, the belief sees it too
    thin = Rect(2.03, 0.8, 0.01, 1.6)
    b = Belief(GRID)
    b.update(cast(LidarSpec(range=3.0, rays=720), (1.0, 1.6, 0.0), WorldGeometry(W, W, (thin,))))
    occ = b.state == OCCUPIED
    assert occ.sum() >= 10
    # each occupied cell lies next to the thin wall
    d = np.min([thin.signed_distance(CENTRES[occ])], axis=0)
    assert d.max() <= math.hypot(LAYER_DEPTH, LAYER_HALF_WIDTH) * H


def test_unknown_rule_and_blocked_mask():
    b = Belief(GRID, unknown="blocked")
    b.update(cast(LidarSpec(range=0.5, rays=90), (1.6, 1.6, 0.0), WorldGeometry(W, W, (Circle(1.9, 1.6, 0.1),))))
    s = b.state
    np.testing.assert_array_equal(b.blocked(), (s == OCCUPIED) | (s == UNKNOWN))
    np.testing.assert_array_equal(b.blocked("free"), s == OCCUPIED)
    assert b.blocked("free").any()
    with pytest.raises(ValueError, match="unknown"):
        b.blocked("maybe")
    with pytest.raises(ValueError, match="unknown"):
        Belief(GRID, unknown="maybe")


def test_unchanged_scan_changes_nothing():
    w = WorldGeometry(W, W, (Circle(2.0, 1.6, 0.3), Rect(0.4, 0.4, 0.5, 0.2)))
    b = Belief(GRID)
    spec = LidarSpec(range=3.0, rays=180)
    assert b.update(cast(spec, (1.0, 1.6, 0.3), w)) is not None
    for _ in range(3):
        assert b.update(cast(spec, (1.0, 1.6, 0.3), w)) is None


def test_noise_and_the_wall_tolerance():
    spec = LidarSpec(range=10.0, rays=360, noise_std=0.01)
    s = cast(spec, (1.2, 1.7, 0.0), WorldGeometry(W, W), rng=1)
    clean = cast(LidarSpec(range=10.0, rays=360), (1.2, 1.7, 0.0), WorldGeometry(W, W))
    assert (s.ranges - clean.ranges).min() > -3 * spec.noise_std  # this draw has no return 3 sigma short
    b = Belief.for_lidar(GRID, spec)
    b.update(s)
    assert not (b.state == OCCUPIED).any()
    # the tolerance is what keeps the wall out: with the default, noisy returns short of it mark cells
    strict = Belief(GRID)
    strict.update(s)
    assert (strict.state == OCCUPIED).any()


# ------------------------------------------------------------------- soundness (hypothesis)
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), inflate_cells=st.floats(math.sqrt(0.5), 3.0))
# oblique returns whose probe point lay a cell beyond the surface, with a margin just above 0.85 cells
@example(seed=257, inflate_cells=0.875)
@example(seed=108, inflate_cells=0.86)
@example(seed=200, inflate_cells=0.9)
def test_never_marks_a_truly_free_cell_occupied(seed, inflate_cells):
    """Noise off, inflate >= half a cell diagonal: every occupied cell is blocked in the true mask."""
    rng = np.random.default_rng(seed)
    shapes = random_layout(rng)
    inflate = inflate_cells * H
    w = WorldGeometry(W, W, tuple(shapes))
    b = Belief(GRID, inflate=inflate)
    drive(w, b, LidarSpec(range=2.0, rays=int(rng.integers(30, 400))), free_path(shapes, rng))
    occ = b.state == OCCUPIED
    true = rasterize(shapes, GRID, inflate)
    assert not (occ & ~true).any(), np.argwhere(occ & ~true)[:5]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6), inflate_cells=st.floats(math.sqrt(0.5), 3.0))
def test_map_cells_are_sound(seed, inflate_cells):
    """A map at the grid's resolution: occupied cells are blocked in the map's inflated mask."""
    from hpfviz.scenario.maps import dilate

    rng = np.random.default_rng(seed)
    cells = rng.random(GRID.shape) < 0.03
    cells |= np.roll(cells, 1, axis=int(rng.integers(2)))  # some two-cell blocks
    boxes = [Rect(ix * H, iy * H, H, H) for iy, ix in np.argwhere(cells)]
    w = WorldGeometry(W, W, cells=cells, cell_size=H)
    b = Belief(GRID, inflate=inflate_cells * H)
    drive(w, b, LidarSpec(range=2.0, rays=360), free_path(boxes, rng))
    occ = b.state == OCCUPIED
    assert not (occ & ~dilate(cells, inflate_cells)).any()


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), inflate_cells=st.floats(0.0, 2.0))
def test_occupied_cells_lie_next_to_an_obstacle(seed, inflate_cells):
    """Any margin, polygons too: an occupied cell's centre lies within max(inflate, 1.25 cells) of an
    obstacle (the first-layer rule reaches at most LAYER_DEPTH deep and LAYER_HALF_WIDTH aside)."""
    rng = np.random.default_rng(seed)
    shapes = random_layout(rng, kinds=("rect", "circle", "polygon"), min_size=0.3 * H)
    inflate = inflate_cells * H
    w = WorldGeometry(W, W, tuple(shapes))
    b = Belief(GRID, inflate=inflate)
    drive(w, b, LidarSpec(range=2.0, rays=180), free_path(shapes, rng))
    occ = b.state == OCCUPIED
    if occ.any():
        d = np.min([s.signed_distance(CENTRES[occ]) for s in shapes], axis=0)
        assert d.max() <= max(inflate, math.hypot(LAYER_DEPTH, LAYER_HALF_WIDTH) * H) + 1e-9


def test_without_margin_the_belief_is_close_to_the_mask():
    """inflate = 0: the first-layer rule matches the rasterised mask on faces at least a cell thick;
    what it gets wrong lies at corners and curved edges.  Measured over 20 random layouts (rects and
    circles, a cell or more across): 92 of 954 occupied cells (10 %) lie outside the mask."""
    rng = np.random.default_rng(11)
    occupied = outside = 0
    for _ in range(20):
        shapes = random_layout(rng, min_size=H)
        w = WorldGeometry(W, W, tuple(shapes))
        b = Belief(GRID)
        drive(w, b, LidarSpec(range=2.0, rays=180), free_path(shapes, rng))
        occ = b.state == OCCUPIED
        occupied += int(occ.sum())
        outside += int((occ & ~rasterize(shapes, GRID)).sum())
    assert occupied > 500
    assert outside / occupied < 0.15


# ------------------------------------------------------------------------------ over time
def test_static_world_settles():
    """Driving (and turning) through a static world, occupied cells seldom turn free again: here
    17 flips against 356 occupied cells at the end (5 %; a cell rule that frees every crossed cell
    flips about as many cells as there are scans)."""
    rng = np.random.default_rng(5)
    spec = LidarSpec(range=2.0, rays=180)
    flips = occupied = 0
    for _ in range(8):
        shapes = random_layout(rng, min_size=H)
        w = WorldGeometry(W, W, tuple(shapes))
        b = Belief(GRID)
        for k, p in enumerate(free_path(shapes, rng, n=80)):
            prev = b.state.copy()
            d = b.update(cast(spec, (p[0], p[1], 0.1 * k), w))
            if d is not None:
                flips += int(np.sum((prev.ravel()[d.indices] == OCCUPIED) & (d.values == FREE)))
        occupied += int((b.state == OCCUPIED).sum())
    assert occupied > 300
    assert flips <= 0.08 * occupied


def test_a_mover_is_cleared_once_it_has_left():
    """A disk crosses in front of the robot and leaves; the robot drives on slowly.  While the
    disk is in view its cells are occupied; once it is gone, every occupied cell is truly blocked
    again (the rays that saw it passed through where it was)."""
    world_w = 6.4
    grid = Grid.for_world(world_w, world_w, H)
    mover = Mover(Circle(3.2, 2.0, 0.3), LinearMotion((0.0, 1.5), bounce=False), world_w, world_w)
    w = WorldGeometry(world_w, world_w, (Rect(5.0, 0.5, 0.4, 0.4),), movers=(mover,))
    b = Belief(grid)
    spec = LidarSpec(range=3.0, rays=360)
    seen_it = False
    for k in range(60):
        t = 0.1 * k
        b.update(cast(spec, (1.5 + 0.01 * k, 1.6, 0.0), w, t=t))
        occ = b.state == OCCUPIED
        true = rasterize(w.shapes_at(t), grid)
        if t < 0.5:
            seen_it |= bool((occ & rasterize([mover.shape_at(t)], grid, 2 * H)).any())
    assert seen_it
    ghost = occ & ~true
    assert ghost.sum() <= 2, np.argwhere(ghost)


def test_diffs_replay_the_belief_at_every_update():
    mover = Mover(Circle(1.6, 2.4, 0.25), LinearMotion((0.8, 0.0)), W, W)
    w = WorldGeometry(W, W, (Rect(0.5, 0.5, 0.6, 0.3),), movers=(mover,))
    b = Belief(GRID, inflate=0.06)
    spec = LidarSpec(range=2.0, rays=180)
    diffs, snapshots = [], []
    for k in range(30):
        d = b.update(cast(spec, (0.8 + 0.04 * k, 1.4, 0.0), w, t=0.1 * k))
        if d is not None:
            diffs.append(d)
            snapshots.append((d.t, b.state.copy()))
    assert len(diffs) > 5
    for t, snap in snapshots:
        np.testing.assert_array_equal(replay(GRID.shape, diffs, until=t), snap)
    np.testing.assert_array_equal(replay(GRID.shape, diffs), b.state)
    assert (replay(GRID.shape, diffs, until=-1.0) == UNKNOWN).all()
    # compact: indices ascending and unique, values are states
    for d in diffs:
        assert (np.diff(d.indices) > 0).all() and set(np.unique(d.values)) <= {UNKNOWN, FREE, OCCUPIED}
