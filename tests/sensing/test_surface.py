"""The compiled surface kernels (wall distance, inward normals, probe offsets, and all three at
once as the belief reads them) against the same rules written as numpy array expressions, bit
for bit, on random scans of random layouts; and the normals against the geometry of a flat face."""

import math

import numpy as np
import pytest

from hpfviz.field.geometry import Circle, Polygon, Rect
from hpfviz.sensing import LidarSpec, WorldGeometry, cast
from hpfviz.sensing.surface import HEAD_ON, inward_normals, probe_offsets, scan_returns, wall_distance

H = 0.05
W = 3.2


def wall_distance_np(ox, oy, cs, sn, width, height):
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(cs > 0, (width - ox) / cs, np.where(cs < 0, -ox / cs, np.inf))
        ty = np.where(sn > 0, (height - oy) / sn, np.where(sn < 0, -oy / sn, np.inf))
    return np.maximum(np.minimum(tx, ty), 0.0)


def inward_normals_np(ends, cs, sn, ranges, obstacle, full_circle, h):
    n = len(ranges)
    out = np.arctan2(sn, cs)
    if n < 3:
        return out, np.zeros(n, dtype=np.bool_)
    step = 2.0 * np.pi / n if full_circle else abs(float(np.arctan2(sn[1], cs[1]) - np.arctan2(sn[0], cs[0])))
    near = np.maximum(2.0 * h, 3.0 * ranges * step)
    far = np.maximum(10.0 * h, near)
    prev, nxt = np.roll(np.arange(n), 1), np.roll(np.arange(n), -1)
    gp = np.hypot(*(ends - ends[prev]).T)
    gn = np.hypot(*(ends[nxt] - ends).T)
    okp = obstacle & obstacle[prev] & (gp <= far)
    okn = obstacle & obstacle[nxt] & (gn <= far)
    if not full_circle:
        okp[0] = okn[-1] = False
    chord = ends[nxt] - ends[prev]
    clen = np.hypot(*chord.T)
    with np.errstate(invalid="ignore", divide="ignore"):
        dev = np.abs(chord[:, 0] * (ends[:, 1] - ends[prev, 1]) - chord[:, 1] * (ends[:, 0] - ends[prev, 0])) / clen
    both = okp & okn & (clen > 0) & (((gp <= near) & (gn <= near)) | (dev <= 0.25 * h))
    tangent = np.where(both[:, None], chord, 0.0)
    one_n = ~both & okn
    one_p = ~both & ~one_n & okp
    tangent[one_n] = (ends[nxt] - ends)[one_n]
    tangent[one_p] = (ends - ends[prev])[one_p]
    have = (both | one_n | one_p) & (np.hypot(*tangent.T) > 0)
    tx, ty = -tangent[:, 1], tangent[:, 0]
    flip = tx * cs + ty * sn < 0
    tx, ty = np.where(flip, -tx, tx), np.where(flip, -ty, ty)
    return np.where(have, np.arctan2(ty, tx), out), have


def probe_offsets_np(normal, cs, sn, depth):
    nx, ny = np.cos(normal), np.sin(normal)
    incidence = nx * cs + ny * sn
    on_ray = incidence >= HEAD_ON
    back = depth / np.maximum(incidence, HEAD_ON)
    return np.where(on_ray, back * cs, depth * nx), np.where(on_ray, back * sn, depth * ny)


def bits(a):
    return np.ascontiguousarray(a).view(np.uint8)


def random_world(rng):
    shapes = []
    for _ in range(rng.integers(2, 7)):
        x, y = rng.uniform(0.3, W - 0.3, 2)
        k = rng.integers(3)
        if k == 0:
            shapes.append(Rect(x, y, *rng.uniform(0.1, 0.8, 2)))
        elif k == 1:
            shapes.append(Circle(x, y, rng.uniform(0.1, 0.5)))
        else:
            m = rng.integers(3, 7)
            ang = np.sort(rng.uniform(0, 2 * np.pi, m))
            rad = rng.uniform(0.1, 0.5, m)
            shapes.append(Polygon(tuple((x + r * np.cos(a), y + r * np.sin(a)) for a, r in zip(ang, rad, strict=True))))
    return WorldGeometry(W, W, tuple(shapes))


@pytest.mark.parametrize("seed", range(6))
def test_kernels_equal_the_array_rules_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    world = random_world(rng)
    compared = 0
    for _ in range(30):
        spec = LidarSpec(range=float(rng.uniform(0.5, 3.5)), rays=int(rng.choice([3, 4, 17, 180, 361])),
                         fov_deg=float(rng.choice([360.0, 120.0, 270.0])), noise_std=float(rng.choice([0.0, 0.01])))
        pose = (*rng.uniform(0.05, W - 0.05, 2), float(rng.uniform(-4, 4)))
        s = cast(spec, pose, world, rng)
        cs, sn = np.cos(s.angles), np.sin(s.angles)
        ox, oy = s.origin
        walls = wall_distance_np(ox, oy, cs, sn, W, W)
        assert np.array_equal(bits(wall_distance(ox, oy, cs, sn, W, W)), bits(walls))
        obstacle = s.hit & (s.ranges < walls - 1e-9)
        normal, have = inward_normals(s.endpoints, cs, sn, s.ranges, obstacle, s.full_circle, H)
        normal_np, have_np = inward_normals_np(s.endpoints, cs, sn, s.ranges, obstacle, s.full_circle, H)
        assert np.array_equal(have, have_np)
        assert np.array_equal(bits(normal), bits(normal_np))
        for a, b in zip(probe_offsets(normal, cs, sn, 0.5 * H), probe_offsets_np(normal, cs, sn, 0.5 * H), strict=True):
            assert np.array_equal(bits(a), bits(b))
        compared += int(have.sum())
        qdx_np, qdy_np = probe_offsets_np(normal_np, cs, sn, 0.5 * H)
        got = scan_returns(ox, oy, cs, sn, s.ranges, s.hit, s.endpoints, s.full_circle, H, W, W, 1e-9, 0.5 * H)
        for a, b in zip(got, (obstacle, normal_np, have_np, qdx_np, qdy_np), strict=True):
            assert np.array_equal(bits(a), bits(b))
    assert compared > 0  # some returns had normals


def test_a_flat_face_has_its_inward_normal_and_probes_behind_it():
    world = WorldGeometry(W, W, (Rect(2.0, 0.2, 0.5, 2.8),))  # the face x = 2.0, facing -x
    spec = LidarSpec(range=3.0, rays=90)
    s = cast(spec, (1.0, 1.6, 0.3), world)
    cs, sn = np.cos(s.angles), np.sin(s.angles)
    obstacle = s.hit & (s.ranges < wall_distance(1.0, 1.6, cs, sn, W, W) - 1e-9)
    normal, have = inward_normals(s.endpoints, cs, sn, s.ranges, obstacle, s.full_circle, H)
    on_face = obstacle & (np.abs(s.endpoints[:, 0] - 2.0) < 1e-9) & (np.abs(s.endpoints[:, 1] - 1.6) < 0.8)
    assert on_face.sum() > 10 and have[on_face].all()
    assert np.allclose(np.cos(normal[on_face]), 1.0) and np.allclose(np.sin(normal[on_face]), 0.0, atol=1e-12)
    qdx, qdy = probe_offsets(normal, cs, sn, 0.5 * H)
    probe_x = s.endpoints[on_face, 0] + qdx[on_face]
    assert np.all(probe_x > 2.0 + 0.5 * H - 1e-9)  # at least half a cell behind the face (more along an oblique ray)
    head_on = on_face & (np.cos(normal) * cs + np.sin(normal) * sn >= HEAD_ON)
    assert head_on.any() and np.allclose(np.hypot(qdx, qdy)[head_on] * (cs * np.cos(normal))[head_on], 0.5 * H)
    assert not math.isnan(float(normal.sum()))
