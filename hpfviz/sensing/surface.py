"""What one scan says about the surfaces it hit: which returns are the outer wall, the surface
normal at each obstacle return, and the probe point behind it.  Per scan, in small compiled kernels.

Normals come from the neighbouring returns of the same scan: the chord through both neighbours
(or the segment to one) is the local tangent, and the normal is the perpendicular pointing away
from the sensor, into the obstacle.  Neighbours count when they are obstacle returns within
``max(2 h, 3 r dtheta)`` of the point, or within ten cells when the three points are collinear to
a quarter cell (a flat face seen at a grazing angle, whose returns lie far apart); a lone
return keeps the ray's direction and no normal.

The probe point of a return p is where the belief looks for evidence that the obstacle has
gone (:mod:`hpfviz.sensing.belief`): ``PROBE_DEPTH`` cells behind the surface, on the ray when
the ray meets the surface within 60 degrees of head-on (then the ray that saw p, cast again
from the same pose, passes right through it), else along the normal (a grazing ray's own line
runs just under a curved surface, too shallow to be a safe probe).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Probe points lie this many cells behind the surface.
PROBE_DEPTH = 0.5

#: Incidence (cosine of the angle between ray and normal) from which the probe lies on the ray.
HEAD_ON = 0.5


def wall_distance(ox: float, oy: float, cs: np.ndarray, sn: np.ndarray, width: float, height: float) -> np.ndarray:
    """Distance [m] along each ray from ``(ox, oy)`` to the outer wall of ``[0, W] x [0, H]``."""
    out = np.empty(len(cs))
    _wall_distance(float(ox), float(oy), _f64(cs), _f64(sn), float(width), float(height), out)
    return out


def inward_normals(ends: np.ndarray, cs: np.ndarray, sn: np.ndarray, ranges: np.ndarray, obstacle: np.ndarray,
                   full_circle: bool, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(angle [rad] of the inward normal, or of the ray where there is none; has a normal)`` per ray."""
    n = len(ranges)
    out = np.arctan2(sn, cs)
    if n < 3:
        return out, np.zeros(n, dtype=np.bool_)
    tx, ty, have = np.empty(n), np.empty(n), np.empty(n, dtype=np.bool_)
    _tangent_normals(_f64(ends).reshape(n, 2), _f64(cs), _f64(sn), _f64(ranges),
                     np.ascontiguousarray(obstacle, dtype=np.bool_), bool(full_circle), _ray_step(cs, sn, full_circle),
                     float(h), tx, ty, have)
    # numpy's arctan2, not the compiled one: the two differ in the last bit on some machines
    return np.where(have, np.arctan2(ty, tx), out), have


def probe_offsets(normal: np.ndarray, cs: np.ndarray, sn: np.ndarray, depth: float) -> tuple[np.ndarray, np.ndarray]:
    """Offsets ``(dx, dy)`` [m] from each return to its probe point, ``depth`` [m] behind the surface."""
    qdx, qdy = np.empty(len(normal)), np.empty(len(normal))
    _probe_offsets(np.cos(normal), np.sin(normal), _f64(cs), _f64(sn), float(depth), qdx, qdy)
    return qdx, qdy


def scan_returns(ox: float, oy: float, cs: np.ndarray, sn: np.ndarray, ranges: np.ndarray, hit: np.ndarray,
                 ends: np.ndarray, full_circle: bool, h: float, width: float, height: float, wall_tolerance: float,
                 depth: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What the belief reads of one scan, ``(obstacle, normal, has_normal, qdx, qdy)`` per ray: the
    returns short of the wall by more than ``wall_tolerance`` [m] (:func:`wall_distance`), their
    :func:`inward_normals` and the :func:`probe_offsets` ``depth`` [m] behind them; the arrays
    float64 and contiguous."""
    n = len(ranges)
    obstacle, have = np.empty(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_)
    tx, ty = np.empty(n), np.empty(n)
    step = _ray_step(cs, sn, full_circle) if n >= 3 else 0.0
    _returns(float(ox), float(oy), cs, sn, ranges, hit, ends, bool(full_circle), step, float(h), float(width),
             float(height), float(wall_tolerance), obstacle, tx, ty, have)
    normal = np.arctan2(sn, cs)
    if n >= 3:
        normal = np.where(have, np.arctan2(ty, tx), normal)
    qdx, qdy = np.empty(n), np.empty(n)
    _probe_offsets(np.cos(normal), np.sin(normal), cs, sn, float(depth), qdx, qdy)
    return obstacle, normal, have, qdx, qdy


def _f64(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def _ray_step(cs: np.ndarray, sn: np.ndarray, full_circle: bool) -> float:
    """The angle [rad] between neighbouring rays."""
    n = len(cs)
    return 2.0 * np.pi / n if full_circle else abs(float(np.arctan2(sn[1], cs[1]) - np.arctan2(sn[0], cs[0])))


# The kernels below compute what the numpy expressions of their docstrings do, element by element in
# the same order of operations (so with the same rounding); the transcendental functions whose
# compiled and numpy versions can differ (arctan2) stay with numpy in the callers.

@njit(cache=True)
def _wall_distance(ox, oy, cs, sn, width, height, out):
    """``out[k]``: the distance to the wall along ray ``k`` (:func:`wall_distance`)."""
    for k in range(cs.shape[0]):
        c, s = cs[k], sn[k]
        tx = (width - ox) / c if c > 0 else (-ox / c if c < 0 else math.inf)
        ty = (height - oy) / s if s > 0 else (-oy / s if s < 0 else math.inf)
        out[k] = max(min(tx, ty), 0.0)


@njit(cache=True)
def _returns(ox, oy, cs, sn, ranges, hit, ends, full_circle, step, h, width, height, tol, obstacle, tx, ty, have):
    """The obstacle returns of :func:`scan_returns` and, from three rays on, their tangent normals."""
    _wall_distance(ox, oy, cs, sn, width, height, tx)
    for k in range(ranges.shape[0]):
        obstacle[k] = hit[k] and ranges[k] < tx[k] - tol
    if ranges.shape[0] >= 3:
        _tangent_normals(ends, cs, sn, ranges, obstacle, full_circle, step, h, tx, ty, have)


@njit(cache=True)
def _tangent_normals(ends, cs, sn, ranges, obstacle, full_circle, step, h, tx, ty, have):
    """The inward perpendicular ``(tx, ty)`` of each return's tangent and whether it has one
    (:func:`inward_normals`): the chord through both neighbours when both count, else the
    segment to the one that does."""
    n = ranges.shape[0]
    quarter = 0.25 * h
    for i in range(n):
        p = i - 1 if i > 0 else n - 1
        q = i + 1 if i < n - 1 else 0
        near = max(2.0 * h, 3.0 * ranges[i] * step)
        far = max(10.0 * h, near)
        ex, ey = ends[i, 0], ends[i, 1]
        gp = math.hypot(ex - ends[p, 0], ey - ends[p, 1])
        gn = math.hypot(ends[q, 0] - ex, ends[q, 1] - ey)
        okp = obstacle[i] and obstacle[p] and gp <= far and (full_circle or i > 0)
        okn = obstacle[i] and obstacle[q] and gn <= far and (full_circle or i < n - 1)
        cx, cy = ends[q, 0] - ends[p, 0], ends[q, 1] - ends[p, 1]
        clen = math.hypot(cx, cy)
        both = okp and okn and clen > 0
        if both and not (gp <= near and gn <= near):
            both = abs(cx * (ey - ends[p, 1]) - cy * (ex - ends[p, 0])) / clen <= quarter
        if both:
            ux, uy = cx, cy
        elif okn:
            ux, uy = ends[q, 0] - ex, ends[q, 1] - ey
        elif okp:
            ux, uy = ex - ends[p, 0], ey - ends[p, 1]
        else:
            ux, uy = 0.0, 0.0
        have[i] = (both or okn or okp) and math.hypot(ux, uy) > 0
        a, b = -uy, ux
        if a * cs[i] + b * sn[i] < 0:
            a, b = -a, -b
        tx[i], ty[i] = a, b


@njit(cache=True)
def _probe_offsets(ncs, nsn, cs, sn, depth, qdx, qdy):
    """The probe offsets of :func:`probe_offsets`, from the normals' cosines and sines."""
    for k in range(cs.shape[0]):
        incidence = ncs[k] * cs[k] + nsn[k] * sn[k]
        if incidence >= HEAD_ON:
            back = depth / incidence
            qdx[k], qdy[k] = back * cs[k], back * sn[k]
        else:
            qdx[k], qdy[k] = depth * ncs[k], depth * nsn[k]
