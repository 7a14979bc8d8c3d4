"""Triangle meshes for the viser scene: ear clipping, extruded obstacles, the potential surface.

Pure numpy.  Vertices are ``(V, 3)`` float32 [m], faces ``(F, 3)`` uint32 vertex indices,
counter-clockwise seen from +z (outward normals).
"""

from __future__ import annotations

import numpy as np


def polygon_area(points: np.ndarray) -> float:
    """Signed area [m^2] of a polygon ``(K, 2)`` (shoelace): positive when counter-clockwise."""
    p = np.asarray(points, dtype=float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def ear_clip(points: np.ndarray) -> np.ndarray:
    """Triangulate a simple polygon ``(K, 2)`` (convex or concave, either orientation) by ear
    clipping.  Returns ``(K - 2, 3)`` int indices into ``points``, each triangle counter-clockwise.

    O(K^2) per ear, O(K^3) worst case: fine for the editor's polygons (caps in hpfviz.limits).
    Repeated consecutive vertices and collinear vertices are tolerated."""
    p = np.asarray(points, dtype=float)
    k = len(p)
    if k < 3:
        return np.zeros((0, 3), dtype=np.int64)
    idx = list(range(k))
    if polygon_area(p) < 0:
        idx.reverse()
    fan = _convex_fan(p, idx)
    if fan is not None:  # strictly convex (circles, rectangles): every fan triangle is an ear
        return fan
    tris: list[tuple[int, int, int]] = []
    eps = 1e-12 * max(1.0, float(np.ptp(p, axis=0).max()) ** 2)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def inside(pt, a, b, c) -> bool:
        return cross(a, b, pt) >= -eps and cross(b, c, pt) >= -eps and cross(c, a, pt) >= -eps

    guard = 0
    while len(idx) > 3 and guard < 4 * k * k:
        guard += 1
        n = len(idx)
        clipped = False
        for j in range(n):
            i0, i1, i2 = idx[j - 1], idx[j], idx[(j + 1) % n]
            a, b, c = p[i0], p[i1], p[i2]
            cr = cross(a, b, c)
            if cr <= eps:  # reflex or degenerate: degenerate ears (zero area) are dropped
                if abs(cr) <= eps:
                    idx.pop(j)
                    clipped = True
                    break
                continue
            if any(inside(p[m], a, b, c) for m in idx if m not in (i0, i1, i2) and not (
                    np.array_equal(p[m], a) or np.array_equal(p[m], b) or np.array_equal(p[m], c))):
                continue
            tris.append((i0, i1, i2))
            idx.pop(j)
            clipped = True
            break
        if not clipped:  # not simple (self-intersecting): fall back to a fan on what is left
            for j in range(1, len(idx) - 1):
                tris.append((idx[0], idx[j], idx[j + 1]))
            idx = idx[:0]
            break
    if len(idx) == 3 and abs(cross(p[idx[0]], p[idx[1]], p[idx[2]])) > eps:
        tris.append((idx[0], idx[1], idx[2]))
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def _convex_fan(p: np.ndarray, idx: list[int]) -> np.ndarray | None:
    """The fan triangulation from ``idx[0]`` when the polygon ``p[idx]`` (counter-clockwise) is
    strictly convex and winds once -- what ear clipping would return up to the choice of
    diagonals, in O(K) instead of O(K^3) -- else None (concave, degenerate or self-crossing)."""
    q = p[idx]
    e = np.roll(q, -1, axis=0) - q  # edge i: q[i] -> q[i+1]
    en = np.roll(e, -1, axis=0)
    cr = e[:, 0] * en[:, 1] - e[:, 1] * en[:, 0]
    eps = 1e-12 * max(1.0, float(np.ptp(p, axis=0).max()) ** 2)
    if not np.all(cr > eps):
        return None
    turn = np.arctan2(cr, np.einsum("ij,ij->i", e, en)).sum()  # 2 pi for a simple convex polygon
    if abs(turn - 2.0 * np.pi) > 1e-6:
        return None
    ia = np.asarray(idx)
    j = np.arange(1, len(idx) - 1)
    return np.stack([np.full(len(j), ia[0]), ia[j], ia[j + 1]], axis=1).astype(np.int64)


def circle_polygon(cx: float, cy: float, r: float, segments: int = 40) -> np.ndarray:
    """Regular ``segments``-gon ``(segments, 2)`` [m] inscribed in the circle, counter-clockwise."""
    a = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    return np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1)


def extrude(points: np.ndarray, height: float, z0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Prism over the polygon ``(K, 2)`` from z0 to z0 + height [m]: ``(vertices (2K, 3), faces)``
    with a top cap (ear clipped), a bottom cap and the side walls."""
    p = np.asarray(points, dtype=float)
    if polygon_area(p) < 0:
        p = p[::-1]
    k = len(p)
    bottom = np.column_stack([p, np.full(k, z0)])
    top = np.column_stack([p, np.full(k, z0 + height)])
    verts = np.vstack([bottom, top])
    cap = ear_clip(p)
    faces = [cap + k, cap[:, ::-1]]  # top faces up (ccw), bottom faces down
    i = np.arange(k)
    j = (i + 1) % k
    faces.append(np.stack([i, j, j + k], axis=1))
    faces.append(np.stack([i, j + k, i + k], axis=1))
    return verts.astype(np.float32), np.vstack(faces).astype(np.uint32)


def merge_meshes(meshes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate ``[(vertices, faces), ...]`` into one mesh (one scene node for all obstacles)."""
    if not meshes:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    verts, faces, off = [], [], 0
    for v, f in meshes:
        verts.append(v)
        faces.append(f + off)
        off += len(v)
    return np.vstack(verts).astype(np.float32), np.vstack(faces).astype(np.uint32)


def height_surface(
    height: np.ndarray, resolution: float, max_vertices_per_side: int = 96
) -> tuple[np.ndarray, np.ndarray, int]:
    """Surface mesh over a cell-centred grid of heights ``(ny, nx)`` [m] (NaN = hole).

    The grid is downsampled by an integer stride so each side has at most
    ``max_vertices_per_side`` vertices; vertex (j, i) sits at the centre of cell
    ``(j*stride, i*stride)``.  Quads with a NaN corner are dropped (obstacles become holes).
    Returns ``(vertices (V, 3) float32, faces (F, 3) uint32, stride)``."""
    h = np.asarray(height, dtype=float)
    ny, nx = h.shape
    stride = max(1, int(np.ceil(max(nx, ny) / max_vertices_per_side)))
    sub = h[::stride, ::stride]
    my, mx = sub.shape
    ys = (np.arange(my) * stride + 0.5) * resolution
    xs = (np.arange(mx) * stride + 0.5) * resolution
    X, Y = np.meshgrid(xs, ys)
    verts = np.column_stack([X.ravel(), Y.ravel(), np.nan_to_num(sub, nan=0.0).ravel()]).astype(np.float32)
    if mx < 2 or my < 2:
        return verts, np.zeros((0, 3), np.uint32), stride
    jj, ii = np.meshgrid(np.arange(my - 1), np.arange(mx - 1), indexing="ij")
    a = (jj * mx + ii).ravel()
    b, c, d = a + 1, a + mx + 1, a + mx
    ok = np.isfinite(sub)
    good = (ok[:-1, :-1] & ok[:-1, 1:] & ok[1:, 1:] & ok[1:, :-1]).ravel()
    a, b, c, d = a[good], b[good], c[good], d[good]
    faces = np.vstack([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.uint32)
    return verts, faces, stride


def grid_lines(height: np.ndarray, resolution: float, stride: int, every: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Lines along x and y over a height grid: every ``every``-th row and column of the
    downsampled vertex grid that :func:`height_surface` builds with ``stride``.

    ``height`` (ny, nx) [m], NaN = hole (segments touching a hole are dropped).  Returns
    ``(segments (N, 2, 3) float32 [m], endpoint heights (N, 2) [m])`` -- the heights let the
    caller colour the lines like the heat map."""
    sub = np.asarray(height, dtype=float)[::stride, ::stride]
    my, mx = sub.shape
    xs = (np.arange(mx) * stride + 0.5) * resolution
    ys = (np.arange(my) * stride + 0.5) * resolution
    X, Y = np.meshgrid(xs, ys)
    P = np.stack([X, Y, sub], axis=-1)
    segs = []
    rows = np.arange(0, my, every)
    cols = np.arange(0, mx, every)
    if mx > 1:
        segs.append(np.stack([P[rows, :-1], P[rows, 1:]], axis=-2).reshape(-1, 2, 3))
    if my > 1:
        segs.append(np.stack([P[:-1, cols], P[1:, cols]], axis=-2).reshape(-1, 2, 3))
    if not segs:
        return np.zeros((0, 2, 3), np.float32), np.zeros((0, 2))
    s = np.concatenate(segs)
    s = s[np.all(np.isfinite(s[..., 2]), axis=1)]
    return s.astype(np.float32), s[..., 2].copy()
