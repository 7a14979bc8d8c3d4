"""Map importers: ROS map_server (YAML + PGM/PNG), MovingAI (``.map`` / ``.scen``), plain images.

Every importer returns an :class:`Occupancy`: ``blocked`` ``(ny, nx)`` bool with **row 0 at
the bottom** (y = 0, y up, as everywhere in hpfviz), the cell size ``resolution`` [m], the
file's ``origin`` ``[x, y, yaw]`` ([m], [m], [rad]) and the source path.

Frames
------
The scenario frame puts the lower-left corner of the map's lower-left cell at ``(0, 0)``, x
along the image columns, y along the image rows *upwards*; cell ``(iy, ix)`` covers
``[ix h, (ix+1) h] x [iy h, (iy+1) h]``.  A ROS map frame point ``p_map`` is
``origin_xy + R(yaw) p_scenario`` (map_server's convention: the origin is the pose of the
lower-left pixel's corner); :meth:`Occupancy.to_map_frame` / :meth:`Occupancy.from_map_frame`
convert.

* **ROS map_server**: a pixel's occupancy is ``p = (255 - v) / 255`` (``v / 255`` when
  ``negate``), ``v`` the grey value (the mean of R, G, B for colour images).  ``trinary`` and
  ``scale``: ``p > occupied_thresh`` is occupied, ``p < free_thresh`` free, anything between is
  *unknown* (for ``scale`` the in-between values are costs; hpfviz has no costs, so they are
  unknown too).  ``raw``: ``v`` is the occupancy in percent, 255 (= -1) unknown.  Image row 0 is
  the top of the map.  Unknown cells are blocked unless ``unknown="free"``.
* **MovingAI** (``.map``): header ``type octile`` / ``height H`` / ``width W`` / ``map``, then H
  rows of W characters; ``.``, ``G``, ``S`` are free and ``@``, ``O``, ``T``, ``W`` blocked.  Row 0
  of the file is the **top** (MovingAI's y runs downwards), so file cell ``(x, y)`` becomes
  scenario cell ``(iy, ix) = (H - 1 - y, x)`` with centre ``((x + 0.5) c, (H - 1 - y + 0.5) c)``
  for the cell size ``c`` [m] (default 1 m per cell; MovingAI maps carry no scale).
  ``.scen`` lines (tab-separated): bucket, map, width, height, start x, start y, goal x, goal y,
  optimal length [cells] (8-connected, diagonal sqrt 2, no corner cutting).
* **Images** (PNG, PGM, ...): grey ``v / 255 < threshold`` is blocked (dark = obstacle), with an
  explicit cell size.

Large maps are downsampled (:meth:`Occupancy.downsample`, block-max: an obstacle never vanishes)
or cropped (:meth:`Occupancy.crop`, metres in the scenario frame) only when asked.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from ..errors import UserError

MOVINGAI_FREE = frozenset(".GS")
MOVINGAI_BLOCKED = frozenset("@OTW")
ROS_MODES = ("trinary", "scale", "raw")
IMAGE_SUFFIXES = (".png", ".pgm", ".pnm", ".ppm", ".bmp", ".gif", ".tif", ".tiff", ".jpg", ".jpeg")


# ---------------------------------------------------------------------- occupancy
@dataclass(frozen=True)
class Occupancy:
    """An imported occupancy grid.

    ``blocked`` (ny, nx) bool, row 0 at y = 0 (the bottom); ``unknown`` (ny, nx) bool marks the
    cells the file left unknown (already folded into ``blocked`` or not, per ``unknown=``);
    ``resolution`` cell size [m]; ``origin`` ``(x [m], y [m], yaw [rad])`` as written in the file
    (``(0, 0, 0)`` for formats without one); ``source`` the file read; ``warnings`` tolerated quirks.
    """

    blocked: np.ndarray
    resolution: float
    origin: tuple[float, float, float]
    source: str
    kind: str
    unknown: np.ndarray | None = None
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = field(default=())
    image: str | None = None  # the image file read (ROS maps), None otherwise

    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape

    @property
    def nx(self) -> int:
        return self.blocked.shape[1]

    @property
    def ny(self) -> int:
        return self.blocked.shape[0]

    @property
    def width(self) -> float:
        """Extent along x [m]."""
        return self.nx * self.resolution

    @property
    def height(self) -> float:
        """Extent along y [m]."""
        return self.ny * self.resolution

    @property
    def free_fraction(self) -> float:
        return float(1.0 - self.blocked.mean())

    def summary(self) -> str:
        """One line: size, resolution, extent, blocked share, and what was done to it."""
        extra = "".join(f"; {n}" for n in self.notes)
        return (
            f"{Path(self.source).name}: {self.nx}x{self.ny} cells at {self.resolution:g} m "
            f"= {self.width:g} m x {self.height:g} m, {100 * (1 - self.free_fraction):.1f}% blocked{extra}"
        )

    # -- frames -------------------------------------------------------------------
    def to_map_frame(self, points: np.ndarray) -> np.ndarray:
        """Scenario-frame points (N, 2) [m] -> the file's map frame (ROS ``origin`` applied)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        x0, y0, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        return np.stack([x0 + c * p[:, 0] - s * p[:, 1], y0 + s * p[:, 0] + c * p[:, 1]], axis=1)

    def from_map_frame(self, points: np.ndarray) -> np.ndarray:
        """Map-frame points (N, 2) [m] -> scenario frame (inverse of :meth:`to_map_frame`)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        x0, y0, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = p[:, 0] - x0, p[:, 1] - y0
        return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1)

    def is_blocked(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: scenario-frame points (N, 2) [m] in a blocked cell or outside the map."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        ix = np.floor(p[:, 0] / self.resolution).astype(int)
        iy = np.floor(p[:, 1] / self.resolution).astype(int)
        inside = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        out = np.ones(len(p), dtype=bool)
        out[inside] = self.blocked[iy[inside], ix[inside]]
        return out

    # -- resizing -----------------------------------------------------------------
    def downsample(self, k: int) -> "Occupancy":
        """Merge k x k cells into one (block-max: blocked if any member is blocked).  A partial
        block at the top/right edge is padded with blocked cells (outside the map is a wall).
        The new resolution is ``k * resolution``."""
        k = int(k)
        if k < 1:
            raise UserError(f"{self.source}: downsample must be a positive integer, got {k}")
        if k == 1:
            return self
        ny, nx = self.shape
        py, px = -ny % k, -nx % k

        def pool(a: np.ndarray) -> np.ndarray:
            a = np.pad(a, ((0, py), (0, px)), constant_values=True)
            return a.reshape(a.shape[0] // k, k, a.shape[1] // k, k).any(axis=(1, 3))

        unknown = None if self.unknown is None else pool(self.unknown)
        note = f"downsampled x{k} (block-max) from {nx}x{ny} at {self.resolution:g} m to {self.resolution * k:g} m"
        return replace(self, blocked=_ro(pool(self.blocked)), unknown=_ro(unknown),
                       resolution=self.resolution * k, notes=self.notes + (note,))

    def crop(self, box: tuple[float, float, float, float]) -> "Occupancy":
        """Keep the cells overlapping ``[x0, x1] x [y0, y1]`` [m] (scenario frame of this map);
        the origin moves to the new lower-left corner."""
        x0, y0, x1, y1 = (float(v) for v in box)
        if not (x1 > x0 and y1 > y0):
            raise UserError(f"{self.source}: crop {list(box)} must be [x0, y0, x1, y1] with x1 > x0 and y1 > y0")
        h = self.resolution
        i0, i1 = max(0, int(math.floor(x0 / h + 1e-9))), min(self.nx, int(math.ceil(x1 / h - 1e-9)))
        j0, j1 = max(0, int(math.floor(y0 / h + 1e-9))), min(self.ny, int(math.ceil(y1 / h - 1e-9)))
        if i1 - i0 < 2 or j1 - j0 < 2:
            raise UserError(
                f"{self.source}: crop {list(box)} keeps fewer than 2x2 cells of the "
                f"{self.width:g} m x {self.height:g} m map"
            )
        ox, oy = self.to_map_frame(np.array([[i0 * h, j0 * h]]))[0]
        note = f"cropped to cells x {i0}..{i1 - 1}, y {j0}..{j1 - 1} ({(i1 - i0) * h:g} m x {(j1 - j0) * h:g} m)"
        unknown = None if self.unknown is None else self.unknown[j0:j1, i0:i1]
        return replace(self, blocked=_ro(self.blocked[j0:j1, i0:i1]), unknown=_ro(unknown),
                       origin=(float(ox), float(oy), self.origin[2]), notes=self.notes + (note,))

    # -- onto a scenario grid --------------------------------------------------------
    def resample(self, nx: int, ny: int, resolution: float) -> np.ndarray:
        """Blocked cells (ny, nx) of a grid with cell size ``resolution`` [m] laid over this map
        (same lower-left corner): a grid cell is blocked when any map cell overlapping its interior
        is blocked, or when it extends beyond the map (outside is a wall).  Exact identity when
        the grids coincide; obstacles never vanish when coarsening."""
        if (nx, ny) == (self.nx, self.ny) and math.isclose(resolution, self.resolution, rel_tol=1e-9):
            return self.blocked.copy()
        h, hm = float(resolution), self.resolution
        # 2-D prefix sums of blocked cells, padded so lookups beyond the map count as blocked
        pad = 1
        b = np.pad(self.blocked, ((0, pad), (0, pad)), constant_values=True).astype(np.int64)
        S = np.zeros((b.shape[0] + 1, b.shape[1] + 1), dtype=np.int64)
        S[1:, 1:] = b.cumsum(0).cumsum(1)

        def ranges(n: int, nmap: int) -> tuple[np.ndarray, np.ndarray]:
            lo = np.floor(np.arange(n) * h / hm + 1e-9).astype(int)
            hi = np.ceil((np.arange(n) + 1) * h / hm - 1e-9).astype(int)  # exclusive
            lo = np.clip(lo, 0, nmap)
            hi = np.clip(np.maximum(hi, lo + 1), 0, nmap + pad)
            return lo, hi

        ilo, ihi = ranges(nx, self.nx)
        jlo, jhi = ranges(ny, self.ny)
        J0, I0 = np.meshgrid(jlo, ilo, indexing="ij")
        J1, I1 = np.meshgrid(jhi, ihi, indexing="ij")
        count = S[J1, I1] - S[J0, I1] - S[J1, I0] + S[J0, I0]
        return count > 0

    def signed_clearance(self, points: np.ndarray) -> np.ndarray:
        """Approximate signed distance [m] (N,) from scenario-frame points (N, 2) to the nearest
        blocked cell or the map border: the Euclidean distance transform sampled at the point's
        cell, minus half a cell (so a blocked cell's centre is ~ -h/2).  Negative = collision."""
        edt = _edt_cached(self.blocked.tobytes(), self.shape)
        p = np.atleast_2d(np.asarray(points, dtype=float))
        h = self.resolution
        ix = np.clip(np.floor(p[:, 0] / h).astype(int), 0, self.nx - 1)
        iy = np.clip(np.floor(p[:, 1] / h).astype(int), 0, self.ny - 1)
        d = (edt[iy, ix] - 0.5) * h
        walls = np.minimum.reduce([p[:, 0], self.width - p[:, 0], p[:, 1], self.height - p[:, 1]])
        return np.where(self.is_blocked(p), np.minimum(-0.5 * h, walls), np.minimum(d, walls))


@functools.lru_cache(maxsize=4)  # each entry: the grid's bytes and its float64 distances
def _edt_cached(buf: bytes, shape: tuple[int, int]) -> np.ndarray:
    from scipy import ndimage

    blocked = np.frombuffer(buf, dtype=bool).reshape(shape)
    return ndimage.distance_transform_edt(~blocked)


def _ro(a: np.ndarray | None) -> np.ndarray | None:
    if a is None:
        return None
    a = np.ascontiguousarray(a, dtype=bool)
    a.setflags(write=False)
    return a


# ---------------------------------------------------------------------- ROS map_server
def load_ros_map(
    yaml_path: str | Path,
    unknown: Literal["blocked", "free"] = "blocked",
    negate: bool | None = None,
    find_image_beside: bool = False,
) -> Occupancy:
    """Read a ROS map_server map: the YAML (keys ``image``, ``resolution``, ``origin [x, y, yaw]``,
    ``negate``, ``occupied_thresh``, ``free_thresh``, optional ``mode``) and its image.

    ``image`` is resolved against the YAML's directory.  When it names a missing file the error
    names that file; with ``find_image_beside=True`` a file of the same name next to the YAML is
    used instead (e.g. a map saved with an absolute path on another machine).  ``negate``
    overrides the file's value.  Unknown keys are ignored (e.g. nav2's ``map_type``).
    """
    import yaml

    path = Path(yaml_path)
    src = str(path)
    text = _read_text(path, "ROS map YAML")
    try:
        meta = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise UserError(f"{src}: not valid YAML: {' '.join(str(exc).split())}") from None
    if not isinstance(meta, dict):
        raise UserError(f"{src}: a ROS map YAML must be a mapping of keys (image, resolution, origin, ...)")
    warnings: list[str] = []
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise UserError(f"{src}: missing required key '{key}'")
    res = _number(meta["resolution"], src, "resolution")
    if not res > 0:
        raise UserError(f"{src}: resolution must be > 0 m, got {meta['resolution']!r}")
    origin = meta["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) not in (2, 3):
        raise UserError(f"{src}: origin must be [x, y, yaw], got {origin!r}")
    origin = tuple(_number(v, src, f"origin[{i}]") for i, v in enumerate(origin))
    if len(origin) == 2:
        origin = origin + (0.0,)
        warnings.append("origin has no yaw; using 0")
    mode = meta.get("mode", "trinary")
    if mode not in ROS_MODES:
        raise UserError(f"{src}: mode must be one of {', '.join(ROS_MODES)}, got {mode!r}")
    occ_t = _number(meta.get("occupied_thresh", 0.65), src, "occupied_thresh")
    free_t = _number(meta.get("free_thresh", 0.196), src, "free_thresh")
    for key, default in (("occupied_thresh", 0.65), ("free_thresh", 0.196), ("negate", 0)):
        if key not in meta:
            warnings.append(f"no '{key}' key; using {default}")
    if not (0.0 <= free_t <= occ_t <= 1.0):
        raise UserError(
            f"{src}: thresholds must satisfy 0 <= free_thresh <= occupied_thresh <= 1, got {free_t} and {occ_t}"
        )
    neg = meta.get("negate", 0)
    if neg not in (0, 1, True, False):
        raise UserError(f"{src}: negate must be 0 or 1, got {neg!r}")
    neg = bool(neg) if negate is None else bool(negate)

    image_name = meta["image"]
    if not isinstance(image_name, str) or not image_name.strip():
        raise UserError(f"{src}: image must be a file name, got {image_name!r}")
    img_path = path.parent / image_name
    if not img_path.is_file():
        beside = path.parent / Path(image_name).name
        if find_image_beside and beside.is_file():
            warnings.append(f"image {image_name} not found; used {beside.name} next to the YAML")
            img_path = beside
        else:
            hint = ""
            if beside.is_file():
                hint = f" (a file {beside.name} exists next to the YAML: fix the path or pass find_image_beside)"
            else:
                near = sorted(p.name for p in path.parent.glob(f"{path.stem}*") if p.suffix.lower() in IMAGE_SUFFIXES)
                if near:
                    hint = f" (images beside the YAML: {', '.join(near)})"
            raise UserError(f"{src}: image file {image_name} not found at {img_path}{hint}")

    grey = _read_grey(img_path)  # (rows, cols) float in [0, 255], row 0 = top
    if mode == "raw":
        unknown_mask = (grey > 100.5)
        occupied = ~unknown_mask & (grey > occ_t * 100.0)
    else:
        p = grey / 255.0 if neg else (255.0 - grey) / 255.0
        occupied = p > occ_t
        unknown_mask = ~occupied & ~(p < free_t)
    occupied, unknown_mask = np.flipud(occupied), np.flipud(unknown_mask)
    blocked = occupied | unknown_mask if unknown == "blocked" else occupied
    return Occupancy(blocked=_ro(blocked), resolution=res, origin=origin, source=src, kind="ros",
                     unknown=_ro(unknown_mask), warnings=tuple(warnings), image=str(img_path))


def _read_grey(path: Path) -> np.ndarray:
    """Grey values (rows, cols) in [0, 255] of an image, row 0 at the top.  The pixel count is
    checked from the header against the grid-cell cap before anything is decoded (a small
    compressed file can expand to gigabytes), and Pillow's own bomb guard is set to that cap."""
    from PIL import Image, UnidentifiedImageError

    from .. import limits

    Image.MAX_IMAGE_PIXELS = limits.MAX_CELLS  # Pillow refuses twice this outright, warns above it
    try:
        with Image.open(path) as im:
            w, h = im.size
            if w * h > limits.MAX_CELLS:
                raise UserError(f"{path}: image is {w}x{h} = {w * h} pixels, over the cap of {limits.MAX_CELLS} "
                                "grid cells (HPFVIZ_MAX_CELLS); downscale it")
            im.load()
            if im.mode in ("1", "L", "P", "I", "I;16", "F", "LA"):
                a = np.asarray(im.convert("L") if im.mode in ("1", "P", "LA") else im, dtype=float)
                if im.mode in ("I", "I;16"):  # 16-bit greys: scale to 0..255
                    top = 65535.0 if a.max() > 255 else 255.0
                    a = a * (255.0 / top)
            else:
                a = np.asarray(im.convert("RGB"), dtype=float).mean(axis=2)
    except UserError:
        raise
    except Image.DecompressionBombError:
        raise UserError(f"{path}: image has more pixels than the cap of {limits.MAX_CELLS} grid cells "
                        "(HPFVIZ_MAX_CELLS); downscale it") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise UserError(f"{path}: cannot read image: {exc}") from None
    if a.ndim != 2 or min(a.shape) < 2:
        raise UserError(f"{path}: image must be at least 2x2 pixels, got {a.shape}")
    return a


# ---------------------------------------------------------------------- MovingAI
def load_movingai_map(path: str | Path, strict: bool = False) -> Occupancy:
    """Read a MovingAI ``.map`` (cell size 1 m; scale it with :func:`scaled`).

    A missing ``type`` line (seen in the wild) is tolerated with a warning unless ``strict``.
    Rows are flipped so row 0 of ``blocked`` is the bottom (the file's last row)."""
    src = str(path)
    lines = _read_text(Path(path), "MovingAI map").splitlines()
    header: dict[str, str] = {}
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        i += 1
        if not line:
            continue
        if line.lower() == "map":
            break
        key, _, value = line.partition(" ")
        key = key.lower()
        if key not in ("type", "height", "width"):
            raise UserError(f"{src}: line {i}: unexpected header line {line[:40]!r} (expected type/height/width/map)")
        header[key] = value.strip()
    else:
        raise UserError(f"{src}: no 'map' line ending the header (type octile / height H / width W / map)")
    warnings = []
    if "type" not in header:
        if strict:
            raise UserError(f"{src}: header lacks the 'type octile' line")
        warnings.append("header lacks the 'type octile' line; assumed octile")
    elif header["type"] != "octile":
        warnings.append(f"map type {header['type']!r} read as a plain grid")
    dims = {}
    for key in ("height", "width"):
        if key not in header:
            raise UserError(f"{src}: header lacks the '{key}' line")
        try:
            dims[key] = int(header[key])
        except ValueError:
            raise UserError(f"{src}: {key} must be an integer, got {header[key]!r}") from None
        if dims[key] < 2:
            raise UserError(f"{src}: {key} must be at least 2, got {dims[key]}")
    H, W = dims["height"], dims["width"]
    from .. import limits

    if H * W > limits.MAX_CELLS:
        raise UserError(f"{src}: {W}x{H} = {W * H} cells, over the cap of {limits.MAX_CELLS} grid cells (HPFVIZ_MAX_CELLS)")
    rows = [ln.rstrip("\r\n") for ln in lines[i:]]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != H:
        raise UserError(f"{src}: header says height {H} but {len(rows)} map rows follow")
    grid = np.empty((H, W), dtype=bool)
    for r, row in enumerate(rows):
        if len(row) != W:
            raise UserError(f"{src}: map row {r} (line {i + r + 1}) has {len(row)} characters, header says width {W}")
        bad = set(row) - MOVINGAI_FREE - MOVINGAI_BLOCKED
        if bad:
            c = min(row.index(ch) for ch in bad)
            raise UserError(f"{src}: map row {r} column {c}: unknown terrain character {row[c]!r}")
        grid[r] = [ch in MOVINGAI_BLOCKED for ch in row]
    return Occupancy(blocked=_ro(np.flipud(grid)), resolution=1.0, origin=(0.0, 0.0, 0.0), source=src,
                     kind="movingai", warnings=tuple(warnings))


def scaled(occ: Occupancy, cell_size: float) -> Occupancy:
    """The same cells with a new cell size [m] (MovingAI and image maps carry no scale)."""
    if not cell_size > 0:
        raise UserError(f"{occ.source}: cell_size must be > 0 m, got {cell_size}")
    return replace(occ, resolution=float(cell_size))


@dataclass(frozen=True)
class ScenEntry:
    """One ``.scen`` line.  Cells are MovingAI's (x right, y **down**); ``optimal_length`` [cells]."""

    line: int
    bucket: int
    map_name: str
    map_width: int
    map_height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float

    def start_xy(self, cell_size: float = 1.0) -> tuple[float, float]:
        """Start cell centre in the scenario frame (y up) [m]."""
        return _movingai_center(self.start, self.map_height, cell_size)

    def goal_xy(self, cell_size: float = 1.0) -> tuple[float, float]:
        """Goal cell centre in the scenario frame (y up) [m]."""
        return _movingai_center(self.goal, self.map_height, cell_size)


def _movingai_center(cell: tuple[int, int], height: int, c: float) -> tuple[float, float]:
    x, y = cell
    return ((x + 0.5) * c, (height - 1 - y + 0.5) * c)


def load_scen(path: str | Path) -> list[ScenEntry]:
    """Parse a MovingAI ``.scen`` file (``version 1`` header optional; a missing final newline
    is fine).  Errors name the file and the line."""
    src = str(path)
    out: list[ScenEntry] = []
    for n, raw in enumerate(_read_text(Path(path), "MovingAI scen").splitlines(), start=1):
        line = raw.strip("\r\n")
        if not line.strip():
            continue
        if n == 1 and line.lower().startswith("version"):
            continue
        cols = line.split("\t")
        if len(cols) != 9:
            cols = line.split()
        if len(cols) != 9:
            raise UserError(
                f"{src}: line {n}: expected 9 fields (bucket, map, width, height, sx, sy, gx, gy, length), "
                f"got {len(cols)}"
            )
        try:
            b, w, h, sx, sy, gx, gy = (int(cols[k]) for k in (0, 2, 3, 4, 5, 6, 7))
            opt = float(cols[8])
        except ValueError:
            raise UserError(f"{src}: line {n}: bucket, size and coordinates must be integers and the length a number")
        if not (0 <= sx < w and 0 <= gx < w and 0 <= sy < h and 0 <= gy < h):
            raise UserError(f"{src}: line {n}: start ({sx}, {sy}) or goal ({gx}, {gy}) outside the {w}x{h} map")
        out.append(ScenEntry(n, b, cols[1], w, h, (sx, sy), (gx, gy), opt))
    if not out:
        raise UserError(f"{src}: no scenario lines")
    return out


# ---------------------------------------------------------------------- images
def load_image_map(path: str | Path, cell_size: float, threshold: float = 0.5, negate: bool = False) -> Occupancy:
    """A greyscale (or colour: mean of R, G, B) image as an occupancy grid: a pixel is blocked when
    its brightness ``v / 255 < threshold`` (dark = obstacle; ``negate`` flips).  ``cell_size`` [m]
    per pixel.  Image row 0 is the top."""
    if not 0.0 < threshold < 1.0:
        raise UserError(f"{path}: threshold must be in (0, 1), got {threshold}")
    grey = _read_grey(Path(path)) / 255.0
    blocked = grey < threshold
    if negate:
        blocked = ~blocked
    return scaled(Occupancy(blocked=_ro(np.flipud(blocked)), resolution=1.0, origin=(0.0, 0.0, 0.0),
                            source=str(path), kind="image"), cell_size)


# ---------------------------------------------------------------------- the scenario reference
class MapRef(BaseModel):
    """A scenario's reference to a map file (``"map": {"path": ...}`` in scenario JSON).

    Relative paths resolve against the scenario file's directory (``load_scenario`` passes it as
    the validation context ``base_dir``), else against the working directory.  The map is laid over
    the world with its lower-left corner at (0, 0); its extent (after ``crop`` and ``downsample``)
    must equal the world's, which is derived from the map when ``world`` is omitted."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    path: str = Field(min_length=1, max_length=4096, description="Map file: .yaml (ROS), .map (MovingAI), or an image.")
    kind: Literal["auto", "ros", "movingai", "image"] = Field(
        default="auto", description="File format; auto picks by extension (.yaml/.yml ROS, .map MovingAI, else image)."
    )
    cell_size: float | None = Field(
        default=None, gt=0, le=1000, description="Cell size [m] for MovingAI (default 1) and image maps (required)."
    )
    threshold: float | None = Field(
        default=None, gt=0, lt=1, description="Image maps: grey/255 below this is blocked (default 0.5)."
    )
    unknown: Literal["blocked", "free"] = Field(default="blocked", description="ROS unknown cells (205 in trinary).")
    negate: bool | None = Field(default=None, description="Override the file's negate flag (ROS) / invert (image).")
    downsample: int = Field(default=1, ge=1, le=256, description="Merge k x k cells (block-max) after cropping.")
    crop: tuple[float, float, float, float] | None = Field(
        default=None, description="[x0, y0, x1, y1] [m] in the map's own frame (lower-left corner at 0, 0)."
    )
    find_image_beside: bool = Field(
        default=False, description="ROS: if the YAML's image path is missing, use the same file name next to the YAML."
    )

    @field_validator("path")
    @classmethod
    def _resolve(cls, v: str, info: ValidationInfo) -> str:
        base = (info.context or {}).get("base_dir") if isinstance(info.context, dict) else None
        p = Path(os.path.expanduser(v))
        if base is not None and not p.is_absolute():
            p = Path(base) / p
        return str(p)

    def resolved_kind(self) -> str:
        if self.kind != "auto":
            return self.kind
        suffix = Path(self.path).suffix.lower()
        return {".yaml": "ros", ".yml": "ros", ".map": "movingai"}.get(suffix, "image")

    def load(self) -> Occupancy:
        """Read (cached on path, mtime and options), crop, downsample.  Raises :class:`UserError`."""
        p = Path(self.path)
        try:
            mtime = p.stat().st_mtime_ns
        except OSError:
            raise UserError(f"map file {self.path} not found") from None
        return _load_cached(self.model_dump_json(), mtime)


@functools.lru_cache(maxsize=16)
def _load_cached(ref_json: str, _mtime: int) -> Occupancy:
    ref = MapRef.model_validate_json(ref_json)
    kind = ref.resolved_kind()
    if kind == "ros":
        if ref.cell_size is not None:
            raise UserError(f"{ref.path}: a ROS map takes its resolution from the YAML; drop cell_size")
        occ = load_ros_map(ref.path, unknown=ref.unknown, negate=ref.negate, find_image_beside=ref.find_image_beside)
    elif kind == "movingai":
        occ = scaled(load_movingai_map(ref.path), ref.cell_size or 1.0)
    else:
        if ref.cell_size is None:
            raise UserError(f"{ref.path}: an image map needs cell_size [m per pixel]")
        occ = load_image_map(ref.path, ref.cell_size, ref.threshold or 0.5, bool(ref.negate))
    if ref.crop is not None:
        occ = occ.crop(ref.crop)
    return occ.downsample(ref.downsample)


def load_map(path: str | Path, **options) -> Occupancy:
    """Load any supported map; ``options`` are :class:`MapRef` fields (kind, cell_size, threshold,
    unknown, negate, downsample, crop, find_image_beside)."""
    return map_ref(path, **options).load()


def map_ref(path: str | Path, **options) -> MapRef:
    from pydantic import ValidationError

    from ..errors import format_validation_error

    try:
        return MapRef(path=str(path), **options)
    except ValidationError as exc:
        raise UserError(f"map {path}: {format_validation_error(exc)}") from None


def dilate(blocked: np.ndarray, radius_cells: float) -> np.ndarray:
    """Robot-radius inflation of blocked cells (ny, nx): a cell becomes blocked when its centre
    lies within ``radius_cells`` (in cell sizes) of a blocked cell's *square* - the same rule as
    :func:`hpfviz.field.grid.rasterize` with ``inflate`` for shapes."""
    if radius_cells <= 0:
        return blocked
    from scipy import ndimage

    r = int(math.ceil(radius_cells + 0.5))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    d = np.hypot(np.maximum(np.abs(xx) - 0.5, 0.0), np.maximum(np.abs(yy) - 0.5, 0.0))
    return ndimage.binary_dilation(blocked, structure=d <= radius_cells + 1e-12)


def blocked_on_grid(ref: MapRef, nx: int, ny: int, resolution: float, inflate: float = 0.0) -> np.ndarray:
    """The map's blocked cells resampled to a scenario grid (ny, nx), inflated by ``inflate`` [m]."""
    out = ref.load().resample(nx, ny, resolution)
    return dilate(out, inflate / resolution)


# ---------------------------------------------------------------------- scenarios from maps
def world_for(occ: Occupancy, resolution: float | None = None) -> dict:
    """The ``world`` dict whose extent matches the map (grid cell size defaults to the map's)."""
    return {"width": occ.width, "height": occ.height, "resolution": float(resolution or occ.resolution)}


def scenario_from_map(path: str | Path, start, goal, resolution: float | None = None, name: str | None = None,
                      field: dict | None = None, robot: dict | None = None, **options):
    """A :class:`~hpfviz.scenario.Scenario` over a map: world = the map's extent, start/goal [m] in
    the scenario frame (lower-left corner of the map at 0, 0).  ``options`` are :class:`MapRef` fields."""
    ref = map_ref(path, **options)
    occ = ref.load()
    data = {
        "name": name or Path(path).stem,
        "description": f"Imported map {occ.summary()}",
        "world": world_for(occ, resolution),
        "map": ref.model_dump(exclude_defaults=True),
        "start": [float(start[0]), float(start[1])],
        "goal": [float(goal[0]), float(goal[1])],
    }
    if field is not None:
        data["field"] = field
    if robot is not None:
        data["robot"] = robot
    return _validated(data, str(path))


def scenario_from_scen(map_path: str | Path, scen_path: str | Path, index: int = 0, cell_size: float = 1.0,
                       resolution: float | None = None, **kwargs):
    """A scenario for line ``index`` (0-based, counting entries) of a MovingAI ``.scen`` on its map.

    Start and goal are the centres of the scen's cells, converted to y up.  Raises
    :class:`UserError` when the index is out of range, the scen was written for a map of another
    size, or a start/goal cell is blocked."""
    entries = load_scen(scen_path)
    if not -len(entries) <= index < len(entries):
        raise UserError(f"{scen_path}: index {index} out of range (the file has {len(entries)} entries)")
    e = entries[index]
    occ = load_map(map_path, kind="movingai", cell_size=cell_size)
    check_scen_fits(e, occ, scen_path)
    name = kwargs.pop("name", None) or f"{Path(map_path).stem}-scen{index}"
    sc = scenario_from_map(map_path, e.start_xy(cell_size), e.goal_xy(cell_size), resolution=resolution,
                           name=name, kind="movingai", cell_size=cell_size, **kwargs)
    return sc


def check_scen_fits(e: ScenEntry, occ: Occupancy, scen_path) -> None:
    """Raise :class:`UserError` when a ``.scen`` entry does not fit the loaded map."""
    if (e.map_width, e.map_height) != (occ.nx, occ.ny):
        raise UserError(
            f"{scen_path}: line {e.line} is for a {e.map_width}x{e.map_height} map, "
            f"but {Path(occ.source).name} is {occ.nx}x{occ.ny}"
        )
    c = occ.resolution
    for label, cell, xy in (("start", e.start, e.start_xy(c)), ("goal", e.goal, e.goal_xy(c))):
        if occ.is_blocked(np.array([xy]))[0]:
            raise UserError(f"{scen_path}: line {e.line}: {label} cell {cell} is blocked in {Path(occ.source).name}")


def _validated(data: dict, source: str):
    from pydantic import ValidationError

    from ..errors import format_validation_error
    from .models import Scenario

    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise UserError(f"{source}: {format_validation_error(exc)}") from None


# ---------------------------------------------------------------------- helpers
def _read_text(path: Path, what: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{what} file {path} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"cannot read {what} file {path}: {exc}") from None


def _number(v, src: str, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise UserError(f"{src}: {key} must be a number, got {v!r}") from None
    if not math.isfinite(v):
        raise UserError(f"{src}: {key} must be finite, got {v!r}")
    return float(v)


# ---------------------------------------------------------------------- Scenario validation hooks
def map_ref_from_data(data, context):
    """``Scenario`` before-validator: when ``map`` is given and ``world`` is not, derive the world
    from the map's extent (grid cell size = the map's).  Anything invalid is left for the normal
    validation to report."""
    if not isinstance(data, dict) or data.get("map") is None or "world" in data:
        return data
    from pydantic import ValidationError

    try:
        ref = MapRef.model_validate(data["map"], context=context)
    except ValidationError:
        return data
    return {**data, "world": world_for(ref.load())}


def check_world_matches(ref: MapRef, world) -> None:
    """``Scenario`` after-validator: the world's extent must equal the map's (after crop/downsample)."""
    occ = ref.load()
    tol = 1e-6 * max(occ.width, occ.height) + 1e-9
    if abs(world.width - occ.width) > tol or abs(world.height - occ.height) > tol:
        raise ValueError(
            f"world {world.width:g} m x {world.height:g} m does not match the map's extent "
            f"{occ.width:g} m x {occ.height:g} m ({occ.summary()}); omit world to derive it from the map"
        )


MAP_SUFFIXES = (".yaml", ".yml", ".map", *IMAGE_SUFFIXES)


def is_map_path(target) -> bool:
    """True when ``target`` names an existing map file (by extension) rather than a scenario."""
    p = Path(str(target))
    return p.suffix.lower() in MAP_SUFFIXES and p.is_file()


def load_target(target: str, scen: str | None = None, index: int = 0, cell_size: float | None = None,
                start=None, goal=None, **options):
    """What the CLI commands accept as SCENARIO: a preset, a scenario file / JSON text, or a map
    file.  A map needs either ``scen`` (a MovingAI ``.scen``; entry ``index``) or ``start`` and
    ``goal`` [m].  With a scenario, ``scen`` replaces its start/goal by the entry's (the scenario
    must reference the same map)."""
    from . import load_scenario

    if is_map_path(target):
        if scen is not None:
            return scenario_from_scen(target, scen, index, cell_size=cell_size or 1.0, **options)
        if start is None or goal is None:
            raise UserError(f"{target} is a map: give --start X,Y and --goal X,Y [m] or --scen FILE --index I")
        if cell_size is not None:
            options["cell_size"] = cell_size
        return scenario_from_map(target, start, goal, **options)
    sc = load_scenario(target)
    if scen is not None:
        if sc.map is None or sc.map.resolved_kind() != "movingai":
            raise UserError(f"--scen needs a MovingAI map; scenario {target} has no MovingAI map")
        entries = load_scen(scen)
        if not -len(entries) <= index < len(entries):
            raise UserError(f"{scen}: index {index} out of range (the file has {len(entries)} entries)")
        e = entries[index]
        occ = sc.map.load()
        check_scen_fits(e, occ, scen)
        c = occ.resolution
        sc = sc.model_copy(update={"start": e.start_xy(c), "goal": e.goal_xy(c)})
    if start is not None or goal is not None:
        sc = _validated({**sc.model_dump(), "start": list(start or sc.start), "goal": list(goal or sc.goal)},
                        str(target))
    return sc


def map_rects(blocked: np.ndarray, resolution: float) -> list:
    """Blocked cells (ny, nx) as axis-aligned rectangles (:class:`hpfviz.field.geometry.Rect`) [m]:
    horizontal runs merged with identical runs on the rows above.  Their union is exactly the
    blocked cells, so the exact-geometry collision checks of :mod:`hpfviz.sim` see map obstacles."""
    from ..field.geometry import Rect

    h = float(resolution)
    out = []
    active: dict[tuple[int, int], int] = {}  # (x0, x1) -> first row
    ny = blocked.shape[0]
    for iy in range(ny + 1):
        runs = set()
        if iy < ny:
            row = np.concatenate([[False], blocked[iy], [False]]).astype(np.int8)
            d = np.diff(row)
            runs = set(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))
        for run in list(active):
            if run not in runs:
                y0 = active.pop(run)
                out.append(Rect(run[0] * h, y0 * h, (run[1] - run[0]) * h, (iy - y0) * h))
        for run in runs:
            active.setdefault(run, iy)
    return out


class MapGeometry:
    """A duck-typed view of a scenario whose ``shapes()`` adds its map's blocked cells as
    rectangles (see :func:`map_rects`); everything else is the scenario's.  Hand it to
    ``hpfviz.sim.simulate`` / ``simulate_batch`` so collisions with map cells are detected."""

    def __init__(self, scenario):
        self._scenario = scenario
        self._extra = [] if scenario.map is None else map_rects(scenario.map.load().blocked,
                                                                scenario.map.load().resolution)

    def shapes(self):
        return self._scenario.shapes() + self._extra

    def __getattr__(self, name):
        return getattr(self._scenario, name)
