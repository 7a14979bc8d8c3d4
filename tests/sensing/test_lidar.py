"""The lidar: analytic ranges to known shapes, fov and heading, map cells, noise seeding, and a
property test that every ray stops exactly where the collision geometry begins."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hpfviz.field.geometry import Circle, Polygon, Rect, signed_clearance
from hpfviz.sensing import LidarSpec, WorldGeometry, cast
from hpfviz.sensing.lidar import CELL, MISS, SHAPE, WALL
from hpfviz.sensing.raygrid import walk

EMPTY = WorldGeometry(10.0, 10.0)


def one_ray(angle_deg=0.0, rng=20.0):
    return LidarSpec(range=rng, rays=1, fov_deg=1.0), math.radians(angle_deg)


def test_ray_towards_a_circle():
    spec, heading = one_ray(0.0)
    s = cast(spec, (2.0, 5.0, heading), WorldGeometry(10, 10, (Circle(6.0, 5.0, 1.0),)))
    assert s.ranges[0] == pytest.approx(3.0, abs=1e-12)
    assert s.hit[0] and s.kind[0] == SHAPE
    np.testing.assert_allclose(s.endpoints[0], [5.0, 5.0], atol=1e-12)


def test_ray_off_axis_towards_a_circle():
    # a ray at 30 degrees to a disk centred on its line at distance 5: hits at 5 - r
    c = (2.0 + 5 * math.cos(math.radians(30)), 1.0 + 5 * math.sin(math.radians(30)))
    spec, heading = one_ray(30.0)
    s = cast(spec, (2.0, 1.0, heading), WorldGeometry(10, 10, (Circle(*c, 0.5),)))
    assert s.ranges[0] == pytest.approx(4.5, abs=1e-12)


def test_tangent_ray_touches_the_circle():
    # the disk is closed: a ray grazing it at distance r from the centre returns
    spec, heading = one_ray(0.0)
    s = cast(spec, (1.0, 4.0, heading), WorldGeometry(10, 10, (Circle(5.0, 5.0, 1.0),)))
    assert s.kind[0] == SHAPE and s.ranges[0] == pytest.approx(4.0, abs=1e-6)


def test_ray_towards_a_box_face_and_corner():
    box = Rect(6.0, 4.0, 1.0, 2.0)
    w = WorldGeometry(10, 10, (box,))
    for ang, start, expected in ((0.0, (2.0, 5.0), 4.0), (45.0, (3.0, 2.0), 3.0 * math.sqrt(2.0)),
                                 (45.0, (2.0, 2.0), 4.0 * math.sqrt(2.0))):  # the last one: its corner
        spec, heading = one_ray(ang)
        s = cast(spec, (*start, heading), w)
        assert s.ranges[0] == pytest.approx(expected, abs=1e-12)
    # from above: the top face
    spec, heading = one_ray(-90.0)
    s = cast(spec, (6.5, 9.0, heading), w)
    assert s.ranges[0] == pytest.approx(3.0, abs=1e-12)


def test_ray_towards_a_polygon():
    tri = Polygon(((5.0, 4.0), (7.0, 5.0), (5.0, 6.0)))
    spec, heading = one_ray(0.0)
    s = cast(spec, (1.0, 5.0, heading), WorldGeometry(10, 10, (tri,)))
    assert s.ranges[0] == pytest.approx(4.0, abs=1e-12)
    # from the right, the apex at (7, 5)
    spec, heading = one_ray(180.0)
    s = cast(spec, (9.0, 5.0, heading), WorldGeometry(10, 10, (tri,)))
    assert s.ranges[0] == pytest.approx(2.0, abs=1e-12)


def test_walls_and_range():
    s = cast(LidarSpec(range=20.0, rays=4), (3.0, 4.0, 0.0), EMPTY)
    np.testing.assert_allclose(s.ranges, [7.0, 6.0, 3.0, 4.0], atol=1e-12)
    assert (s.kind == WALL).all() and s.hit.all()
    short = cast(LidarSpec(range=2.0, rays=4), (3.0, 4.0, 0.0), EMPTY)
    np.testing.assert_allclose(short.ranges, 2.0)
    assert not short.hit.any() and (short.kind == MISS).all()


def test_fov_and_heading():
    spec = LidarSpec(range=20.0, rays=3, fov_deg=90.0)
    np.testing.assert_allclose(spec.angles(0.0), np.radians([-45.0, 0.0, 45.0]))
    # a wall of boxes only in +y: facing +y the middle ray sees it, facing +x none does
    w = WorldGeometry(10, 10, (Rect(0.0, 7.0, 10.0, 0.5),))
    up = cast(spec, (5.0, 5.0, math.pi / 2), w)
    assert (up.kind == SHAPE).all()
    assert up.ranges[1] == pytest.approx(2.0) and up.ranges[0] == pytest.approx(2.0 * math.sqrt(2.0))
    right = cast(spec, (5.0, 5.0, 0.0), w)
    assert right.kind[1] == WALL and right.ranges[1] == pytest.approx(5.0)
    # full circle: ray 0 along the heading, evenly spaced
    full = LidarSpec(rays=8)
    np.testing.assert_allclose(np.diff(full.angles(1.0)), 2 * np.pi / 8)
    assert full.angles(1.0)[0] == 1.0


def test_map_cells_are_boxes():
    cells = np.zeros((10, 10), dtype=bool)
    cells[5, 7] = True  # the box [3.5, 4.0] x [2.5, 3.0] at 0.5 m cells
    w = WorldGeometry(5.0, 5.0, cells=cells, cell_size=0.5)
    spec, heading = one_ray(0.0)
    s = cast(spec, (1.0, 2.75, heading), w)
    assert s.kind[0] == CELL and s.ranges[0] == pytest.approx(2.5, abs=1e-12)
    # at 45 degrees: its bottom face, then exactly its lower-left corner (a closed box: touching returns)
    spec, heading = one_ray(45.0)
    for start in ((3.25, 2.0), (3.0, 2.0)):
        s = cast(spec, (*start, heading), w)
        assert s.kind[0] == CELL and s.ranges[0] == pytest.approx(0.5 * math.sqrt(2.0), abs=1e-9)
    # a ray that passes beside the cell goes on to the wall
    spec, heading = one_ray(0.0)
    assert cast(spec, (1.0, 3.25, heading), w).kind[0] == WALL


def test_pose_inside_an_obstacle_returns_zero():
    s = cast(LidarSpec(rays=16), (5.0, 5.0, 0.0), WorldGeometry(10, 10, (Circle(5.0, 5.0, 1.0),)))
    assert (s.ranges == 0).all() and s.hit.all()


def test_noise_is_seeded_and_clipped():
    spec = LidarSpec(range=3.0, rays=64, noise_std=0.05)
    w = WorldGeometry(10, 10, (Circle(5.0, 5.0, 1.0),))
    a = cast(spec, (3.0, 5.0, 0.0), w, rng=7)
    b = cast(spec, (3.0, 5.0, 0.0), w, rng=np.random.default_rng(7))
    c = cast(spec, (3.0, 5.0, 0.0), w, rng=8)
    np.testing.assert_array_equal(a.ranges, b.ranges)
    assert not np.array_equal(a.ranges, c.ranges)
    clean = cast(LidarSpec(range=3.0, rays=64), (3.0, 5.0, 0.0), w)
    assert ((a.ranges >= 0) & (a.ranges <= 3.0)).all()
    np.testing.assert_array_equal(a.hit, clean.hit)
    # rays with no return carry no noise
    np.testing.assert_array_equal(a.ranges[~a.hit], 3.0)
    assert 0.02 < np.std(a.ranges[a.hit] - clean.ranges[a.hit]) < 0.1
    with pytest.raises(ValueError, match="seeded rng"):
        cast(spec, (3.0, 5.0, 0.0), w)


@pytest.mark.parametrize("kw, needle", [({"rays": 0}, "rays"), ({"rays": 4097}, "4096"), ({"range": 0}, "range"),
                                        ({"fov_deg": 0}, "fov_deg"), ({"fov_deg": 361}, "fov_deg"),
                                        ({"rate_hz": 0}, "rate_hz"), ({"noise_std": -0.1}, "noise_std"),
                                        ({"unknown": "maybe"}, "unknown")])
def test_spec_guards(kw, needle):
    with pytest.raises(ValueError, match=needle):
        LidarSpec(**kw)


def test_rate_above_integration_rate():
    LidarSpec(rate_hz=100).check_rate(0.01)
    with pytest.raises(ValueError, match="integration rate"):
        LidarSpec(rate_hz=200).check_rate(0.01)


# ------------------------------------------------------------------ against the collision geometry
def random_world(seed):
    rng = np.random.default_rng(seed)
    shapes = []
    for _ in range(rng.integers(1, 7)):
        k = rng.random()
        x, y = rng.uniform(0.5, 5.5, 2)
        if k < 0.4:
            shapes.append(Rect(x, y, *rng.uniform(0.1, 1.5, 2)))
        elif k < 0.75:
            shapes.append(Circle(x, y, rng.uniform(0.1, 0.8)))
        else:
            n = rng.integers(3, 7)
            ang = np.sort(rng.uniform(0, 2 * np.pi, n))
            rad = rng.uniform(0.2, 1.0, n)
            shapes.append(Polygon(tuple((x + r * np.cos(a), y + r * np.sin(a)) for a, r in zip(ang, rad, strict=True))))
    cells = None
    if rng.random() < 0.5:  # a map laid over the world: 0.3 m cells
        cells = rng.random((20, 20)) < 0.04
    return WorldGeometry(6.0, 6.0, tuple(shapes), cells, 0.3), rng


def collision_shapes(w):
    """The exact geometry of the simulator's collision test: the shapes plus every map cell as a box."""
    out = list(w.shapes)
    if w.cells is not None:
        out += [Rect(ix * w.cell_size, iy * w.cell_size, w.cell_size, w.cell_size) for iy, ix in np.argwhere(w.cells)]
    return out


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6))
def test_rays_stop_where_the_collision_geometry_begins(seed):
    w, rng = random_world(seed)
    shapes = collision_shapes(w)
    spec = LidarSpec(range=4.0, rays=90)
    for _ in range(20):
        p = rng.uniform(0.05, 5.95, 2)
        if signed_clearance(p[None], shapes, w.width, w.height)[0] > 1e-6:
            break
    else:
        return
    s = cast(spec, (p[0], p[1], rng.uniform(-np.pi, np.pi)), w)
    d = s.directions
    # every point before the return is clear of the exact geometry (collisions: clearance < 0)
    ts = np.linspace(0.0, 1.0, 200)[None, :, None] * s.ranges[:, None, None]
    pts = (p[None, None, :] + ts * d[:, None, :]).reshape(-1, 2)
    assert signed_clearance(pts, shapes, w.width, w.height).min() > -1e-9
    # and a return lies on the geometry's boundary
    c = signed_clearance(s.endpoints[s.hit], shapes, w.width, w.height)
    assert np.abs(c).max() < 1e-9


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 10**6))
def test_grid_walk_is_the_exact_traversal(seed):
    rng = np.random.default_rng(seed)
    nx, ny, h = 12, 9, 0.25
    o = rng.uniform(0, [nx * h, ny * h])
    ang = rng.uniform(-np.pi, np.pi)
    d = np.array([np.cos(ang), np.sin(ang)])
    t1 = rng.uniform(0, 3.0)
    cells, tin = walk(o, d, 0.0, t1, nx, ny, h)
    # 4-connected, in order, entry times non-decreasing
    steps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
    assert (steps == 1).all() and (np.diff(tin) >= -1e-12).all()
    listed = {tuple(c) for c in cells}
    # every sampled point of the segment inside the grid lies in a listed cell
    ts = np.linspace(0, t1, 2001)
    pts = o[None, :] + ts[:, None] * d[None, :]
    inside = (pts[:, 0] < nx * h) & (pts[:, 1] < ny * h) & (pts >= 0).all(axis=1)
    for x, y in pts[inside]:
        assert (int(y // h), int(x // h)) in listed
    # and every listed cell's square meets the segment
    for (iy, ix), t in zip(cells, tin, strict=True):
        q = o + min(t + 1e-9, t1) * d
        assert ix * h - 1e-9 <= q[0] <= (ix + 1) * h + 1e-9 and iy * h - 1e-9 <= q[1] <= (iy + 1) * h + 1e-9


def test_packed_near_keeps_exactly_the_shapes_whose_box_is_within_reach():
    from hpfviz.sensing.world import Packed

    rng = np.random.default_rng(4)
    shapes = []
    for k in range(40):
        x, y = rng.uniform(0, 10, 2)
        if k % 3 == 0:
            shapes.append(Rect(x, y, *rng.uniform(0.1, 1.0, 2)))
        elif k % 3 == 1:
            shapes.append(Circle(x, y, rng.uniform(0.1, 1.0)))
        else:
            shapes.append(Polygon(((x, y), (x + rng.uniform(0.2, 1), y), (x, y + rng.uniform(0.2, 1)))))
    packed = Packed.of(shapes)
    for _ in range(50):
        px, py, reach = *rng.uniform(-1, 11, 2), float(rng.uniform(0, 4))
        near = packed.near(px, py, reach)

        keep = [s for s in shapes if _box_gap(s.bounds, px, py) <= reach * (1 + 1e-12)]
        want = Packed.of(keep)
        for f in ("rects", "circles", "edges", "edge_start", "poly_bounds"):
            np.testing.assert_allclose(getattr(near, f), getattr(want, f), rtol=0, atol=1e-12)


def _box_gap(bounds, px, py):
    x0, y0, x1, y1 = (float(v) for v in bounds)
    return math.hypot(max(x0 - px, px - x1, 0.0), max(y0 - py, py - y1, 0.0))
