"""The field layers of the lab scene and the drawing heights that come from the field.

Nodes: ``/field/heatmap`` (potential V as an image, viridis, blocked cells grey),
``/field/arrows`` (guidance -grad V, one arrows node, <= max_arrows), ``/field/streamlines``
(kinematic paths, ``Field.trace``, eq. 2, one line-segments node), ``/field/surface`` (V as a
height surface, the 3D view, built on first use) and ``/field/surface_grid`` (a coloured wire
grid on it).  ``add_mesh_simple`` has one colour per mesh, so the grid carries the heat map's
colours in 3D; the floor layers (heat map, arrows, streamlines) hide under the surface.

Heights: in 3D the surface is ``z = lift * Vn(x, y)``, ``Vn`` the potential (NaN filled by the
nearest free cell) normalised to [0, 1] by the colour scale, ``lift = surface_height * L``.
They are filled on first use: a 2D view without runs never reads them.
"""

from __future__ import annotations

import math

import numpy as np
import viser

from .. import colormaps as cm
from .. import meshing
from ..fieldviz import ARROW_LENGTH, bilinear, fill_nan_nearest, quiver
from .gui import LabPanel
from .state import SceneState

PNG_MAX_CELLS = 128 * 128
"""Largest heat map sent as PNG (exact); bigger ones go as JPEG (PNG encoding ~1 ms / 1000 cells)."""
LAYERS = ("heatmap", "arrows", "streamlines", "surface", "surface_grid")


def free_mask(field, pot: np.ndarray) -> np.ndarray:
    """``field.free`` (ny, nx) bool, or the finite cells of ``pot`` for a field without one."""
    return np.asarray(getattr(field, "free", np.isfinite(pot)), dtype=bool)


def filled_potential(field) -> np.ndarray:
    """V (ny, nx) with blocked / NaN cells filled by the nearest free cell's value."""
    pot = np.asarray(field.potential, dtype=float)
    return fill_nan_nearest(np.where(free_mask(field, pot), pot, np.nan))


class FieldLayers:
    """Draws ``state.field`` into ``server.scene`` with the panel's View settings and keeps the
    handles it created (``heatmap``, ``arrows``, ``streamlines``, ``surface``, ``surface_grid``).

    Read-back: ``arrow_count``, ``arrow_stride`` [cells], ``streamline_count``, ``heatmap_rgb``
    (ny, nx, 3) uint8 (the last heat map sent), ``height`` (ny, nx) in [0, 1] or None."""

    def __init__(self, server: viser.ViserServer, state: SceneState, panel: LabPanel, *,
                 max_arrows: int, streamline_seeds: int):
        self.server = server
        self.state = state
        self.panel = panel
        self.max_arrows = int(max_arrows)
        self.streamline_seeds = int(streamline_seeds)
        self.heatmap: viser.ImageHandle | None = None
        self.arrows: viser.ArrowsHandle | None = None
        self.streamlines: viser.LineSegmentsHandle | None = None
        self.surface: viser.MeshHandle | None = None
        self.surface_grid: viser.LineSegmentsHandle | None = None
        self.arrow_count = 0
        self.arrow_stride = 0
        self.streamline_count = 0
        self.heatmap_rgb: np.ndarray | None = None
        self._heatmap_key: tuple[int, int, float] | None = None  # (nx, ny, h) of the heat map on screen
        self.height: np.ndarray | None = None  # filled, normalised potential (ny, nx) in [0, 1]
        self.potential_filled: np.ndarray | None = None
        self._filled_for: object | None = None  # the field potential_filled / height belong to
        self.surface_stale = True
        self.streamline_gen = 0

    # ------------------------------------------------------------------ heights
    def forget_heights(self) -> None:
        """The heights belong to an older field: fill them again on first use."""
        self._filled_for, self.potential_filled, self.height = None, None, None

    def set_heights(self, field, filled: np.ndarray) -> None:
        """Heights of ``field`` from its filled potential (computed by the caller off the lock)."""
        self.potential_filled, self._filled_for = filled, field
        self.height = cm.normalise(filled, self.panel.scale_dropdown.value)

    def ensure_heights(self) -> None:
        """Fill ``potential_filled`` and ``height`` for the current field if they wait."""
        field = self.state.field
        if field is None or self._filled_for is field:
            return
        self.set_heights(field, filled_potential(field))

    def rescale(self) -> None:
        """The colour scale changed: renormalise the heights."""
        self.ensure_heights()
        if self.potential_filled is not None:
            self.height = cm.normalise(self.potential_filled, self.panel.scale_dropdown.value)

    def lift(self) -> float:
        """Height [m] of the surface's top (Vn = 1)."""
        return float(self.panel.surface_slider.value) * self.state.L

    def z_at(self, pts: np.ndarray, offset: float) -> np.ndarray:
        """Heights (N,) [m] of world points (N, 2): on the surface in 3D, ``offset`` above z=0 in 2D."""
        if self.state.flat:
            return np.full(len(pts), offset)
        self.ensure_heights()
        if self.height is not None:
            return bilinear(self.height, pts, self.state.cells[2]) * self.lift() + offset
        return np.full(len(pts), offset)

    def potential_at(self):
        """``V(points (N, 2)) -> (N,)`` sampled from the filled potential, or None without a field."""
        self.ensure_heights()
        pot, h = self.potential_filled, (self.state.grid[2] if self.state.grid else 1.0)
        return None if pot is None else (lambda p: bilinear(pot, p, h))

    # ------------------------------------------------------------------ visibility
    def visible(self, layer: str) -> bool:
        """Whether a field layer should show: its checkbox, and the view (the floor layers hide
        under the 3D surface, which carries the heat-map colours itself)."""
        p, flat = self.panel, self.state.flat
        return {
            "heatmap": bool(p.heatmap_check.value) and flat,
            "arrows": bool(p.arrows_check.value) and flat,
            "streamlines": bool(p.streamlines_check.value) and flat,
            "surface": not flat,
            "surface_grid": not flat,
        }[layer]

    def apply_visibility(self) -> None:
        for layer in LAYERS:
            h = getattr(self, layer)
            if h is not None:
                h.visible = self.visible(layer)

    # ------------------------------------------------------------------ drawing
    def draw_heatmap(self, field) -> None:
        """The heat map of V; nothing is sent when the same picture is on screen already."""
        nx, ny, h = self.state.cells
        pot = np.asarray(field.potential, dtype=float)
        rgb = cm.heatmap_rgb(pot, free_mask(field, pot), self.panel.scale_dropdown.value)
        key = (nx, ny, h)
        if (self._heatmap_key == key and self.heatmap_rgb is not None and np.array_equal(rgb, self.heatmap_rgb)
                and self.heatmap is not None):
            return
        self.heatmap_rgb = rgb
        self._heatmap_key = key
        # PNG is exact but costs ~1 ms per 1000 cells to encode; above 128^2 JPEG (2 ms at 256^2)
        small = nx * ny <= PNG_MAX_CELLS
        self.heatmap = self.server.scene.add_image(
            "/field/heatmap", rgb, render_width=nx * h, render_height=ny * h,
            format="png" if small else "jpeg", jpeg_quality=None if small else 92,
            cast_shadow=False, receive_shadow=False,
            position=(nx * h / 2, ny * h / 2, 0.0), visible=self.visible("heatmap"),
        )

    def draw_arrows(self, field) -> None:
        """Guidance arrows at the panel's spacing (coarser when over ``max_arrows``)."""
        nx, ny, h = self.state.cells
        descent = getattr(field, "descent", None)
        free = np.asarray(getattr(field, "free", np.isfinite(field.potential)), dtype=bool)
        if descent is None:  # duck-typed field without a descent array: sample the guidance
            xs, ys = (np.arange(nx) + 0.5) * h, (np.arange(ny) + 0.5) * h
            X, Y = np.meshgrid(xs, ys)
            descent = np.asarray(field.guidance(np.column_stack([X.ravel(), Y.ravel()]))).reshape(ny, nx, 2)
        a, b, stride = quiver(descent, free, h, int(self.panel.spacing_slider.value), self.max_arrows)
        self.draw_arrow_pairs(a, b, stride)

    def draw_arrow_pairs(self, a: np.ndarray, b: np.ndarray, stride: int) -> None:
        """Arrows from ``a`` to ``b`` (N, 2) [m], every ``stride``-th cell (sizes follow the stride)."""
        nx, ny, h = self.state.cells
        self.arrow_count, self.arrow_stride = len(a), stride
        if len(a) == 0:
            if self.arrows is not None:
                self.arrows.visible = False
            return
        z = 0.004 * self.state.L
        pts = np.stack([np.column_stack([a, np.full(len(a), z)]), np.column_stack([b, np.full(len(b), z)])], axis=1)
        length = ARROW_LENGTH * stride * h
        self.arrows = self.server.scene.add_arrows(
            "/field/arrows", pts.astype(np.float32), np.full((len(a), 3), 250, np.uint8),
            shaft_radius=0.06 * length, head_radius=0.16 * length, head_length=0.35 * length,
            visible=self.visible("arrows"),
        )

    def draw_surface(self) -> None:
        """The potential as a height surface and its coloured wire grid (shown in 3D)."""
        self.ensure_heights()
        if self.height is None:
            return
        self.surface_stale = False
        nx, ny, h = self.state.cells
        free = np.asarray(getattr(self.state.field, "free", np.ones((ny, nx), bool)), dtype=bool)
        lift = self.lift()
        hz = np.where(free, self.height * lift, np.nan)
        v, f, stride = meshing.height_surface(hz, h)
        if len(f) == 0:
            return
        show = not self.state.flat
        self.surface = self.server.scene.add_mesh_simple(
            "/field/surface", v, f, color=(215, 218, 226), side="double", visible=show,
            cast_shadow=False, receive_shadow=False,
        )
        # a coloured wire grid on the surface: height reads as the heat map's colours
        segs, zs = meshing.grid_lines(hz, h, stride, every=2)
        if len(segs):
            segs = segs.copy()
            segs[..., 2] += 0.002 * self.state.L
            cols = cm.viridis(zs / lift if lift > 0 else zs * 0)
            self.surface_grid = self.server.scene.add_line_segments(
                "/field/surface_grid", segs, cols, thickness=1.5, thickness_units="screen", visible=show,
            )

    # ------------------------------------------------------------------ streamlines
    def trace_streamlines(self, field, scenario, gen: int) -> list[np.ndarray] | None:
        """Kinematic paths from the start and a grid of free seeds: segments (M, 2, 2) per path;
        None when a newer field or toggle superseded generation ``gen`` meanwhile.  Runs off
        the scene's lock (it only reads ``field``)."""
        nx, ny, h = int(field.grid.nx), int(field.grid.ny), float(field.grid.resolution)
        free = np.asarray(field.free, dtype=bool)
        k = max(2, math.ceil(math.sqrt(self.streamline_seeds)))
        seeds = [tuple(float(c) for c in scenario.start)]
        for j in np.linspace(0, ny - 1, k + 2)[1:-1].astype(int):
            for i in np.linspace(0, nx - 1, k + 2)[1:-1].astype(int):
                if free[j, i] and len(seeds) < self.streamline_seeds:
                    seeds.append(((i + 0.5) * h, (j + 0.5) * h))
        segs = []
        for s in seeds:
            if gen != self.streamline_gen:
                return None  # superseded: stop spending CPU on it
            path = np.asarray(field.trace(s), dtype=float)
            if len(path) >= 2:
                segs.append(np.stack([path[:-1], path[1:]], axis=1))
        return segs

    def draw_streamlines(self, segs: list[np.ndarray]) -> None:
        self.streamline_count = len(segs)
        if not segs:
            return
        s2 = np.concatenate(segs)
        z = np.full((len(s2), 2, 1), 0.006 * self.state.L)
        cols = np.broadcast_to(np.array([255, 255, 255], np.uint8), (len(s2), 2, 3)).copy()
        self.streamlines = self.server.scene.add_line_segments(
            "/field/streamlines", np.concatenate([s2, z], axis=2).astype(np.float32), cols,
            thickness=1.5, thickness_units="screen", visible=self.visible("streamlines"),
        )
