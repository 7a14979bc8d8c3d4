"""World <-> cell mapping and obstacle rasterisation.  Pure numpy.

Grid convention
---------------
* The world is ``[0, width] x [0, height]`` metres, origin at the lower-left corner, y up.
* ``nx = round(width / resolution)``, ``ny = round(height / resolution)`` cells; the cell
  ``(iy, ix)`` covers ``[ix*h, (ix+1)*h] x [iy*h, (iy+1)*h]`` and its centre is
  ``((ix + 0.5) h, (iy + 0.5) h)``.  Arrays are indexed ``[iy, ix]`` (row 0 at y = 0).

Rasterisation rule (documented once, used everywhere)
-----------------------------------------------------
A cell is *blocked* when its centre lies inside or on the boundary of any obstacle
(after optional inflation by ``inflate`` metres).  So that a thin obstacle never
vanishes, an obstacle that covers no cell centre blocks the cell containing its
bounding-box centre.  Everything outside the world is a wall.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ._types import BoolArray, FloatArray, IntArray, PointLike
from .geometry import Circle, Polygon, Rect, Shape


@dataclass(frozen=True)
class Grid:
    """A uniform cell-centred grid over ``[0, nx*h] x [0, ny*h]``."""

    nx: int
    ny: int
    resolution: float  # h [m]

    @classmethod
    def for_world(cls, width: float, height: float, resolution: float) -> Grid:
        nx = max(1, int(round(width / resolution)))
        ny = max(1, int(round(height / resolution)))
        return cls(nx=nx, ny=ny, resolution=float(resolution))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.ny, self.nx)

    @property
    def width(self) -> float:
        return self.nx * self.resolution

    @property
    def height(self) -> float:
        return self.ny * self.resolution

    def centers(self) -> tuple[FloatArray, FloatArray]:
        """Cell-centre coordinates ``(xs (nx,), ys (ny,))`` [m]."""
        h = self.resolution
        return (np.arange(self.nx, dtype=np.float64) + 0.5) * h, (np.arange(self.ny, dtype=np.float64) + 0.5) * h

    def cell_of(self, points: npt.ArrayLike) -> IntArray:
        """Integer cell indices ``(N, 2)`` as ``(iy, ix)`` of world points ``(N, 2)``, clipped."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        ix = np.clip(np.floor(p[:, 0] / self.resolution).astype(int), 0, self.nx - 1)
        iy = np.clip(np.floor(p[:, 1] / self.resolution).astype(int), 0, self.ny - 1)
        return np.stack([iy, ix], axis=1)

    def center_of(self, iy: int, ix: int) -> tuple[float, float]:
        h = self.resolution
        return ((ix + 0.5) * h, (iy + 0.5) * h)


def inflate_shape(shape: Shape, d: float) -> Shape:
    """Grow a shape by ``d`` metres (rect: by its bounding box; polygon: outward offset of
    vertices along the bisectors — exact for convex shapes, conservative otherwise)."""
    if d <= 0:
        return shape
    if isinstance(shape, Rect):
        return Rect(shape.x - d, shape.y - d, shape.w + 2 * d, shape.h + 2 * d)
    if isinstance(shape, Circle):
        return Circle(shape.x, shape.y, shape.r + d)
    v = shape.array
    c = v.mean(axis=0)
    dirs = v - c
    n = np.linalg.norm(dirs, axis=1, keepdims=True)
    n[n == 0] = 1.0
    return Polygon(tuple(map(tuple, v + d * dirs / n * np.sqrt(2.0))))


def cell_box(s: Shape, grid: Grid) -> tuple[int, int, int, int] | None:
    """The cells ``(i0, i1, j0, j1)`` (inclusive) whose centres may lie in ``s``: those of its
    bounding box; None when it misses the grid.  The bounds are clipped to just outside the grid
    first, so a huge (or infinite) shape cannot overflow the integer conversion."""
    h = grid.resolution
    x0, y0, x1, y1 = s.bounds
    u0, v0, u1, v1 = (float(np.clip(v / h, -2.0, max(grid.nx, grid.ny) + 2.0)) for v in (x0, y0, x1, y1))
    i0 = max(0, int(np.floor(u0 - 0.5)))
    i1 = min(grid.nx - 1, int(np.ceil(u1 - 0.5)))
    j0 = max(0, int(np.floor(v0 - 0.5)))
    j1 = min(grid.ny - 1, int(np.ceil(v1 - 0.5)))
    if i1 < i0 or j1 < j0:
        return None
    return i0, i1, j0, j1


def boxed_shapes(
    shapes: Iterable[Shape], grid: Grid, inflate: float = 0.0
) -> Iterator[tuple[Shape, tuple[int, int, int, int]]]:
    """``(inflated shape, cell_box)`` for every shape whose box meets the grid."""
    for raw in shapes:
        s = inflate_shape(raw, inflate)
        box = cell_box(s, grid)
        if box is not None:
            yield s, box


def rasterize(shapes: Iterable[Shape], grid: Grid, inflate: float = 0.0) -> BoolArray:
    """Occupancy ``(ny, nx)`` bool, True = blocked, by the rule in the module docstring.

    Each shape is tested only on the cells of its bounding box, so the cost is
    proportional to the covered area, not to ``len(shapes) * nx * ny``.
    """
    blocked = np.zeros(grid.shape, dtype=bool)
    h = grid.resolution
    for s, (i0, i1, j0, j1) in boxed_shapes(shapes, grid, inflate):
        xs = (np.arange(i0, i1 + 1) + 0.5) * h
        ys = (np.arange(j0, j1 + 1) + 0.5) * h
        px, py = np.meshgrid(xs, ys)
        inside = s.contains(px, py)
        if inside.any():
            blocked[j0 : j1 + 1, i0 : i1 + 1] |= inside
        else:
            x0, y0, x1, y1 = s.bounds
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            if 0 <= cx < grid.width and 0 <= cy < grid.height:
                blocked[int(cy / h), int(cx / h)] = True
    return blocked


def disk_cells(grid: Grid, point: PointLike, radius: float) -> BoolArray:
    """Bool mask ``(ny, nx)`` of the cells whose centre is within ``radius`` of ``point``,
    always including the cell that contains the point."""
    px, py = float(point[0]), float(point[1])
    h = grid.resolution
    mask = np.zeros((grid.ny, grid.nx), dtype=bool)
    r = max(float(radius), 0.0)
    # only the disk's bounding box is tested (a full-grid test cost ~20 ms at 1024^2)
    i0, i1 = max(int(np.floor((px - r) / h)) - 1, 0), min(int(np.ceil((px + r) / h)) + 1, grid.nx)
    j0, j1 = max(int(np.floor((py - r) / h)) - 1, 0), min(int(np.ceil((py + r) / h)) + 1, grid.ny)
    if i0 < i1 and j0 < j1:
        xs = (np.arange(i0, i1) + 0.5) * h
        ys = (np.arange(j0, j1) + 0.5) * h
        mask[j0:j1, i0:i1] = (xs[None, :] - px) ** 2 + (ys[:, None] - py) ** 2 <= r**2
    fx, fy = px / h, py / h
    if abs(fx) < 2.0**62 and abs(fy) < 2.0**62:  # finite and in int64 range: cell_of, without its arrays
        iy, ix = min(max(math.floor(fy), 0), grid.ny - 1), min(max(math.floor(fx), 0), grid.nx - 1)
    else:
        iy, ix = grid.cell_of(np.array([point]))[0]
    mask[iy, ix] = True
    return mask
