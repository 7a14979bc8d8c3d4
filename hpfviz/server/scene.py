"""The viser scene of the live lab: field, layout, runs, timeline, plots, metrics, 3D view.

One :class:`LabScene` draws into one ``viser.ViserServer`` (one server per lab session).  Its
public methods are called by the session code (engineer S) from worker threads; all of them
only *record* state under a lock and draw what is cheap; the growing trajectories, robot
markers, timeline and plots are drawn by a background flush ticker (~20 Hz) that sends only the
newest state (VISER.md section 7.4: updates coalesce, so pace them yourself).

Scene tree (node names are reused, never unique per update -- VISER.md 7.5)::

    /layout/outline            world border, line segments
    /layout/obstacles          every obstacle, one extruded mesh (polygons ear clipped)
    /layout/obstacle_edges     obstacle outlines, line segments
    /layout/start, /layout/goal  draggable icospheres (drag end -> ``on_edit``), each with a label
    /field/heatmap             potential V as an image (viridis, blocked cells grey)
    /field/arrows              guidance -grad V, ONE arrows node, <= max_arrows
    /field/streamlines         kinematic paths (Field.trace, eq. 2), one line-segments node
    /field/surface             V as a height surface (the 3D view; built on first use)
    /field/surface_grid        coloured wire grid on the surface
    /runs/<slot>/traj/<k>      trajectory chunk k (<= chunk_segments segments), per-vertex colours
    /runs/<slot>/robot         robot marker frame (diff-drive: body + nose show the heading)

Coordinates: world metres, origin at the lower-left corner, y up, z up (viser's default).
The scene is 2D at z ~ 0; in the 3D view the surface is ``z = lift * Vn(x, y)`` with ``Vn`` the
potential normalised to [0, 1] and ``lift = surface_height * max(width, height)``; robots and
trajectories then ride on it (the marble rolling downhill).

Samples pushed with :meth:`LabScene.push_samples` follow ``hpfviz.sim``'s SimResult layout:
``t`` (T,) [s], ``states`` (T, n) with x, y [m] first, ``controls`` (T, m) (forces [N], wheel
speeds [rad/s] or torques [N m]); what is derived from them (distance to goal, speed,
orientation, energy E = K V + |v|^2 / 2) is defined in :mod:`hpfviz.server.runtrace`.
Helpers: :mod:`.fieldviz` (quiver, sampling), :mod:`.meshing` (ear clipping, extrusion, the
surface), :mod:`.colormaps`, :mod:`.panels` (legend, metrics table).

The grid mesh ``/field/surface_grid`` (viridis-coloured lines on the surface) carries the
heat-map colours in 3D, since ``add_mesh_simple`` has one colour per mesh; the floor layers
(heat map, arrows, streamlines) hide in 3D.
"""

from __future__ import annotations

import html
import logging
import math
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import viser
import viser.uplot as vu

from . import colormaps as cm
from . import meshing, panels
from .classic import ClassicOverlay
from .fieldviz import bilinear, fill_nan_nearest, quiver
from .runtrace import EXTRA_KEYS, RunTrace, raw_gain

log = logging.getLogger(__name__)

PNG_MAX_CELLS = 128 * 128
"""Largest heat map sent as PNG (exact); bigger ones go as JPEG (PNG encoding ~1 ms / 1000 cells)."""
PLOT_CLIP = 1e6
"""Plotted values are clipped to +-PLOT_CLIP (a diverging run must not break the plot scales)."""
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "5x", "10x", "50x")
PLOTS = (  # key, title
    ("distance", "distance to goal [m]"),
    ("controls", "control components"),
    ("heading", "orientation [rad]"),
    ("speed", "speed [m/s]"),
    ("energy", "energy [J/kg]"),
)


def _wxyz_z(theta: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by ``theta`` [rad] about +z."""
    return (math.cos(theta / 2.0), 0.0, 0.0, math.sin(theta / 2.0))


# ------------------------------------------------------------------------------- the scene
class LabScene:
    """Everything the lab shows in viser, per the S/V interface (issue 5).

    ``server``: the session's ViserServer.  ``max_arrows``: cap on guidance arrows.
    ``flush_hz``: rate of the background ticker (0 disables it; call :meth:`flush` yourself).
    ``chunk_segments``: K, trajectory segments per line-segments node (each frame re-sends at
    most one chunk per run).  ``plot_points``: samples per uPlot series (resampled).
    ``max_samples``: per-run history cap (older samples are thinned 2:1 beyond it).
    ``dock_panel``: dock viser's control panel on the right so it never covers the scene.
    ``on_edit``: called as ``on_edit({"start": [x, y]})`` / ``on_edit({"goal": [x, y]})`` when a
    marker drag ends (from a viser worker thread).

    Beyond the S/V interface: :meth:`play`, :meth:`pause`, :meth:`live`, :meth:`seek` (the
    timeline), :meth:`set_view` ("2d" | "3d"), :meth:`flush`, :meth:`close`,
    :meth:`plot_data`, :meth:`camera_pose`; read-back for tests and the session:
    ``arrow_count``, ``arrow_stride`` [cells], ``streamline_count``, ``heatmap_rgb``
    (ny, nx, 3) uint8 (last heat map sent), ``message`` ((level, text) of the banner),
    :attr:`view`, :attr:`playhead` [s], :meth:`run_ids`, :meth:`run_color`, :meth:`run_samples`;
    GUI handles ``legend_md``, ``metrics_md``, ``message_md``, ``time_slider``,
    ``speed_dropdown``, ``timeline_buttons``, ``view_button``, ``spacing_slider``, ``...``."""

    def __init__(
        self,
        server: viser.ViserServer,
        *,
        max_arrows: int = 400,
        flush_hz: float = 20.0,
        chunk_segments: int = 256,
        plot_points: int = 400,
        plot_hz: float = 4.0,
        max_samples: int = 100_000,
        streamline_seeds: int = 12,
        dock_panel: bool = True,
    ):
        self.server = server
        self.max_arrows = int(max_arrows)
        self.chunk_segments = max(1, int(chunk_segments))
        self.plot_points = max(2, int(plot_points))
        self.plot_interval = 1.0 / plot_hz if plot_hz > 0 else 0.0
        self.max_samples = int(max_samples)
        self.streamline_seeds = int(streamline_seeds)
        self.on_edit: Callable[[dict], Any] | None = None
        self.on_classic: Callable[[dict], Any] | None = None  # the classic planners' paths, for the page

        self._lock = threading.RLock()
        self._scenario = None
        self._field = None
        self._world = (10.0, 10.0)
        self._runs: dict[str, RunTrace] = {}
        self._order: list[str] = []
        self._mode = "2d"
        self._follow = True
        self._playing = False
        self._t_play = 0.0
        self._speed = 1.0
        self._dirty = False
        self._plots: dict[str, Any] = {}
        self._plots_stale = False
        self._surface_stale = True
        self._plot_sig = None
        self._last_plot = 0.0
        self._last_tick = time.monotonic()
        self._height = None  # filled, normalised potential (ny, nx) in [0, 1]
        self._potential_filled = None
        self._filled_for = None  # the field _potential_filled / _height belong to
        self._grid = None  # (nx, ny, h)
        self._markers: dict[str, Any] = {}
        self._marker_radius = None
        self._outline_key = None  # (W, H) the outline was drawn for
        self._obstacles_key = None  # what /layout/obstacles shows: [(shape, bytes, height)] per polygon
        self._prisms: dict = {}  # extruded prism per polygon key (the current obstacles only)
        self._streamline_gen = 0
        self.arrow_count = 0
        self.arrow_stride = 0
        self.streamline_count = 0
        self.heatmap_rgb: np.ndarray | None = None
        self._heatmap_key = None  # (nx, ny, h) of the heat map on screen
        self.message: tuple[str, str] = ("info", "")

        self.classic = ClassicOverlay(self)  # the "classic planners" toggle (hpfviz/server/classic.py)
        self._build_gui()
        if dock_panel:
            try:
                server.gui.main_panel.dock_right()
            except AttributeError:  # pragma: no cover - older viser
                pass

        @server.on_client_connect
        def _(client) -> None:  # fit the view to this client's canvas
            connected = time.monotonic()
            with self._lock:
                self._camera_to(client)

            @client.camera.on_update
            def _(cam) -> None:
                # the first reports can carry the client's default pose (VISER.md 2): skip 1 s
                if time.monotonic() - connected > 1.0:
                    self._snap_top_down(cam)

        self._stop = threading.Event()
        self._ticker = None
        if flush_hz > 0:
            self._ticker = threading.Thread(
                target=self._tick_loop, args=(1.0 / flush_hz,), name="hpfviz-scene-ticker", daemon=True
            )
            self._ticker.start()

    # ------------------------------------------------------------------------- GUI
    def _build_gui(self) -> None:
        gui = self.server.gui
        try:
            gui.configure_theme(show_share_button=False, control_width="medium")
        except TypeError:  # pragma: no cover - older theme signature
            pass
        self.message_md = gui.add_markdown("")
        tabs = gui.add_tab_group()
        runs_tab = tabs.add_tab("Runs", viser.Icon.PLAYER_PLAY)
        self._plots_tab = tabs.add_tab("Plots", viser.Icon.CHART_LINE)
        view_tab = tabs.add_tab("View", viser.Icon.EYE)
        with runs_tab:
            self.legend_md = gui.add_markdown("_No runs yet._")
            self.timeline_buttons = gui.add_button_group("Timeline", ("Play", "Pause", "Live"))
            self.time_slider = gui.add_slider("time [s]", min=0.0, max=1.0, step=0.01, initial_value=0.0)
            self.speed_dropdown = gui.add_dropdown("speed", SPEEDS, initial_value="1x")
            self.metrics_md = gui.add_markdown("")
            self.classic_md = gui.add_markdown("")
        with view_tab:
            self.view_button = gui.add_button("3D view", icon=viser.Icon.CUBE)
            self.lock_check = gui.add_checkbox(
                "lock top-down", False, hint="2D view: snap the camera back to straight down after an orbit")
            self.heatmap_check = gui.add_checkbox("heat map", True)
            self.scale_dropdown = gui.add_dropdown("colour scale", ("linear", "equalised"), initial_value="linear")
            self.arrows_check = gui.add_checkbox("arrows", True)
            self.spacing_slider = gui.add_slider("arrow spacing [cells]", min=1, max=64, step=1, initial_value=1)
            self.streamlines_check = gui.add_checkbox("streamlines", False)
            self.classic_check = gui.add_checkbox(
                "classic planners", False, hint="A*, Theta*, RRT-Connect paths of this layout and their metrics")
            self.surface_slider = gui.add_slider("3D height [x size]", min=0.05, max=1.0, step=0.05, initial_value=0.3)

        @self.timeline_buttons.on_click
        def _(event) -> None:
            v = event.target.value
            if v == "Play":
                self.play()
            elif v == "Pause":
                self.pause()
            else:
                self.live()

        @self.time_slider.on_update
        def _(event) -> None:
            if event.client is not None:  # a user scrub, not our own playhead update
                self.seek(float(event.target.value))

        @self.speed_dropdown.on_update
        def _(event) -> None:
            with self._lock:
                self._speed = float(str(event.target.value).rstrip("x"))

        @self.view_button.on_click
        def _(event) -> None:
            self.set_view("3d" if self._mode == "2d" else "2d")

        @self.heatmap_check.on_update
        def _(event) -> None:
            self._apply_visibility()

        @self.scale_dropdown.on_update
        def _(event) -> None:
            with self._lock:
                if self._field is not None:
                    self._ensure_height()
                    self._height = cm.normalise(self._potential_filled, self.scale_dropdown.value)
                    self._draw_heatmap(self._field)
                    self._surface_stale = True
                    if self._mode == "3d":
                        self._draw_surface()
                    self._restyle_all()

        @self.arrows_check.on_update
        def _(event) -> None:
            self._apply_visibility()

        @self.spacing_slider.on_update
        def _(event) -> None:
            with self._lock:
                if self._field is not None:
                    self._draw_arrows(self._field)

        @self.streamlines_check.on_update
        def _(event) -> None:
            if event.target.value:
                self._start_streamlines()
            self._apply_visibility()

        @self.classic_check.on_update
        def _(event) -> None:
            if event.target.value:
                self.classic.update(self._field, self._scenario)
            else:
                self.classic.clear()

        @self.surface_slider.on_update
        def _(event) -> None:
            with self._lock:
                self._surface_stale = True
                if self._field is not None and self._mode == "3d":
                    self._draw_surface()
                self._restyle_all()

    def _node(self, name: str):
        return self.server.scene._handle_from_node_name.get(name)

    def _layer_visible(self, name: str) -> bool:
        """Whether a field layer should show: its checkbox, and the view (the floor layers hide
        under the 3D surface, which carries the heat-map colours itself)."""
        flat = self._mode == "2d"
        return {
            "/field/heatmap": bool(self.heatmap_check.value) and flat,
            "/field/arrows": bool(self.arrows_check.value) and flat,
            "/field/streamlines": bool(self.streamlines_check.value) and flat,
            "/field/surface": not flat,
            "/field/surface_grid": not flat,
        }[name]

    def _apply_visibility(self) -> None:
        for name in ("/field/heatmap", "/field/arrows", "/field/streamlines", "/field/surface", "/field/surface_grid"):
            h = self._node(name)
            if h is not None:
                h.visible = self._layer_visible(name)

    # ----------------------------------------------------------------------- layout
    @property
    def _L(self) -> float:
        return float(max(self._world))

    def set_layout(self, scenario) -> None:
        """World outline, obstacles (one extruded mesh), start/goal markers; camera top-down.

        ``scenario`` is duck-typed: ``world.width/height`` [m], ``start``, ``goal`` (x, y) [m] and
        either ``shapes()`` (hpfviz.field.geometry shapes) or ``obstacles`` (rect/circle/polygon)."""
        W, H = float(scenario.world.width), float(scenario.world.height)
        with self._lock:
            self._scenario = scenario
            resized = self._world != (W, H)
            self._world = (W, H)
            L = self._L
            scene = self.server.scene
            if self._outline_key != (W, H) or self._node("/layout/outline") is None:  # only when the world changed
                corners = np.array([[0, 0], [W, 0], [W, H], [0, H]], float)
                seg = np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)
                seg3 = np.concatenate([seg, np.full((4, 2, 1), 0.002 * L)], axis=2)
                scene.add_line_segments(
                    "/layout/outline", seg3, np.full((4, 2, 3), 30, np.uint8), thickness=4.0, thickness_units="screen"
                )
                self._outline_key = (W, H)
            self._draw_obstacles()
            r = 0.018 * L
            for key, color in (("start", (40, 200, 60)), ("goal", (220, 40, 40))):
                p = [float(c) for c in getattr(scenario, key)]
                h = self._markers.get(key)
                if h is None or self._marker_radius != r:
                    h = scene.add_icosphere(f"/layout/{key}", radius=r, color=color, position=(*p, self._marker_z(p)),
                                            cast_shadow=False)
                    self._attach_drag(h, key)
                    self._markers[key] = h
                    # a child of the marker, so it follows every move and drag
                    scene.add_label(f"/layout/{key}/label", key, position=(0.0, 1.4 * r, 0.0),
                                    font_screen_scale=0.8, anchor="bottom-center")
                else:
                    h.position = (*p, self._marker_z(p))
            self._marker_radius = r
            if resized or self._grid is None:
                self._apply_camera()
            self._dirty = True

    def _obstacle_polygons(self) -> list[np.ndarray]:
        sc = self._scenario
        shapes = sc.shapes() if hasattr(sc, "shapes") else list(getattr(sc, "obstacles", []))
        polys = []
        for s in shapes:
            if hasattr(s, "r"):
                polys.append(meshing.circle_polygon(float(s.x), float(s.y), float(s.r)))
            elif hasattr(s, "points"):
                polys.append(np.asarray(s.points, dtype=float))
            else:
                x, y, w, h = float(s.x), float(s.y), float(s.w), float(s.h)
                polys.append(np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]]))
        return polys

    def _draw_obstacles(self) -> None:
        """The obstacle mesh and outlines; re-sent only when an obstacle or the prism height
        changed (a start/goal drag re-draws nothing here), each prism built once (cached)."""
        scene = self.server.scene
        polys = self._obstacle_polygons()
        top = self._obstacle_height()
        if not polys:
            for name in ("/layout/obstacles", "/layout/obstacle_edges"):
                if self._node(name) is not None:
                    self._node(name).visible = False
            self._obstacles_key = None
            return
        keys = [(p.shape, p.tobytes(), top) for p in polys]
        if keys == self._obstacles_key and self._node("/layout/obstacles") is not None:
            return
        prisms = {k: self._prisms.get(k) or meshing.extrude(p, top) for k, p in zip(keys, polys)}
        self._prisms = prisms  # only the current obstacles' prisms are kept
        self._obstacles_key = keys
        v, f = meshing.merge_meshes([prisms[k] for k in keys])
        scene.add_mesh_simple(
            "/layout/obstacles", v, f, color=(70, 72, 84), flat_shading=True, side="double",
            cast_shadow=False, receive_shadow=False,
        )
        edges = np.concatenate([np.stack([p, np.roll(p, -1, axis=0)], axis=1) for p in polys])
        edges3 = np.concatenate([edges, np.full((len(edges), 2, 1), top * 1.01)], axis=2)
        scene.add_line_segments(
            "/layout/obstacle_edges", edges3, np.full((len(edges), 2, 3), 15, np.uint8),
            thickness=2.0, thickness_units="screen",
        )

    def _obstacle_height(self) -> float:
        """Obstacle prism height [m]: flat footprints in 2D; in 3D low blocks on the floor, seen
        through the holes they cut in the potential surface (tall walls would hide the surface)."""
        return (0.03 if self._mode == "3d" else 0.01) * self._L

    def _attach_drag(self, handle, key: str) -> None:
        @handle.on_drag
        def _(event) -> None:
            if event.phase == "start" or event.end_position is None:
                return
            W, H = self._world
            eps = 1e-3 * self._L
            x = float(np.clip(event.end_position[0], eps, W - eps))
            y = float(np.clip(event.end_position[1], eps, H - eps))
            event.target.position = (x, y, self._marker_z((x, y)))
            if event.phase == "end":
                self._emit_edit({key: [x, y]})

    def _emit_edit(self, edit: dict) -> None:
        cb = self.on_edit
        if cb is None:
            return
        try:
            cb(edit)
        except Exception as exc:  # noqa: BLE001 - the session rejects the edit: say why, keep serving
            self.set_message(f"edit rejected: {exc}", "error")

    # ------------------------------------------------------------------------ field
    def set_field(self, field, scenario) -> None:
        """Heat map of V, guidance arrows (one node, density from the GUI slider, <= max_arrows),
        streamlines (if ticked), and the 3D height surface.

        ``field``: ``potential`` (ny, nx) (NaN outside free space), ``descent`` (ny, nx, 2) =
        -grad V [1/m], ``free`` (ny, nx) bool, ``grid`` with ``nx, ny, resolution`` [m], and
        optionally ``trace(start) -> (M, 2)`` (eq. 2) for streamlines."""
        g = field.grid
        nx, ny, h = int(g.nx), int(g.ny), float(g.resolution)
        pot = np.asarray(field.potential, dtype=float)
        free = np.asarray(getattr(field, "free", np.isfinite(pot)), dtype=bool)
        with self._lock:
            if self._scenario is not scenario:
                self.set_layout(scenario)
            self._field = field
            if self._grid != (nx, ny, h):
                self.spacing_slider.max = max(2, max(nx, ny) // 4)
            self._grid = (nx, ny, h)
            self._draw_arrows(field)  # first: an edit's new arrows are what the user waits for
            self._draw_heatmap(field)
            self._surface_stale = True
            eager = self._mode == "3d" or bool(self._runs)
            if not eager:  # 2D, no runs: nothing reads the heights now; _ensure_height fills them on first use
                self._filled_for, self._potential_filled, self._height = None, None, None
        if eager:
            filled = fill_nan_nearest(np.where(free, pot, np.nan))  # off the lock: pushes go on meanwhile
        with self._lock:
            if self._field is not field:
                return  # a newer field arrived meanwhile; it draws the rest
            if eager:
                self._potential_filled, self._filled_for = filled, field
                self._height = cm.normalise(filled, self.scale_dropdown.value)
            if self._mode == "3d":
                self._draw_surface()
            self._restyle_all()  # energy (K V) and the heights depend on the field
        if self.streamlines_check.value:
            self._start_streamlines()
        if self.classic_check.value:
            self.classic.update(field, scenario)

    def _ensure_height(self) -> None:
        """Fill ``_potential_filled`` (NaN-free V) and ``_height`` (normalised) for the current
        field if :meth:`set_field` left them for later (2D view, no runs)."""
        with self._lock:
            field = self._field
            if field is None or self._filled_for is field:
                return
            pot = np.asarray(field.potential, dtype=float)
            free = np.asarray(getattr(field, "free", np.isfinite(pot)), dtype=bool)
            self._potential_filled = fill_nan_nearest(np.where(free, pot, np.nan))
            self._height = cm.normalise(self._potential_filled, self.scale_dropdown.value)
            self._filled_for = field

    def _draw_heatmap(self, field) -> None:
        nx, ny, h = self._grid
        pot = np.asarray(field.potential, dtype=float)
        free = np.asarray(getattr(field, "free", np.isfinite(pot)), dtype=bool)
        rgb = cm.heatmap_rgb(pot, free, self.scale_dropdown.value)
        key = (nx, ny, h)
        if (self._heatmap_key == key and self.heatmap_rgb is not None and np.array_equal(rgb, self.heatmap_rgb)
                and self._node("/field/heatmap") is not None):
            return  # the same picture is on screen already: no re-encoding, nothing sent
        self.heatmap_rgb = rgb
        self._heatmap_key = key
        # PNG is exact but costs ~1 ms per 1000 cells to encode; above 128^2 JPEG (2 ms at 256^2)
        small = nx * ny <= PNG_MAX_CELLS
        self.server.scene.add_image(
            "/field/heatmap", rgb, render_width=nx * h, render_height=ny * h,
            format="png" if small else "jpeg", jpeg_quality=None if small else 92,
            cast_shadow=False, receive_shadow=False,
            position=(nx * h / 2, ny * h / 2, 0.0), visible=self._layer_visible("/field/heatmap"),
        )

    def _draw_arrows(self, field) -> None:
        nx, ny, h = self._grid
        descent = getattr(field, "descent", None)
        free = np.asarray(getattr(field, "free", np.isfinite(field.potential)), dtype=bool)
        if descent is None:  # duck-typed field without a descent array: sample the guidance
            xs, ys = (np.arange(nx) + 0.5) * h, (np.arange(ny) + 0.5) * h
            X, Y = np.meshgrid(xs, ys)
            descent = np.asarray(field.guidance(np.column_stack([X.ravel(), Y.ravel()]))).reshape(ny, nx, 2)
        a, b, stride = quiver(descent, free, h, int(self.spacing_slider.value), self.max_arrows)
        self.arrow_count, self.arrow_stride = len(a), stride
        name = "/field/arrows"
        if len(a) == 0:
            if self._node(name) is not None:
                self._node(name).visible = False
            return
        z = 0.004 * self._L
        pts = np.stack([np.column_stack([a, np.full(len(a), z)]), np.column_stack([b, np.full(len(b), z)])], axis=1)
        length = 0.8 * stride * h
        self.server.scene.add_arrows(
            name, pts.astype(np.float32), np.full((len(a), 3), 250, np.uint8),
            shaft_radius=0.06 * length, head_radius=0.16 * length, head_length=0.35 * length,
            visible=self._layer_visible("/field/arrows"),
        )

    def _lift(self) -> float:
        return float(self.surface_slider.value) * self._L

    def _draw_surface(self) -> None:
        self._ensure_height()
        if self._height is None:
            return
        self._surface_stale = False
        nx, ny, h = self._grid
        free = np.asarray(getattr(self._field, "free", np.ones((ny, nx), bool)), dtype=bool)
        lift = self._lift()
        hz = np.where(free, self._height * lift, np.nan)
        v, f, stride = meshing.height_surface(hz, h)
        if len(f) == 0:
            return
        show = self._mode == "3d"
        self.server.scene.add_mesh_simple(
            "/field/surface", v, f, color=(215, 218, 226), side="double", visible=show,
            cast_shadow=False, receive_shadow=False,
        )
        # a coloured wire grid on the surface: height reads as the heat map's colours
        segs, zs = meshing.grid_lines(hz, h, stride, every=2)
        if len(segs):
            segs = segs.copy()
            segs[..., 2] += 0.002 * self._L
            cols = cm.viridis(zs / lift if lift > 0 else zs * 0)
            self.server.scene.add_line_segments(
                "/field/surface_grid", segs, cols, thickness=1.5, thickness_units="screen", visible=show,
            )

    def _start_streamlines(self) -> None:
        with self._lock:
            field, sc = self._field, self._scenario
            if field is None or not hasattr(field, "trace"):
                return
            self._streamline_gen += 1
            gen = self._streamline_gen
        threading.Thread(target=self._streamlines_job, args=(field, sc, gen), daemon=True,
                         name="hpfviz-streamlines").start()

    def _streamlines_job(self, field, sc, gen: int) -> None:
        try:
            nx, ny, h = int(field.grid.nx), int(field.grid.ny), float(field.grid.resolution)
            free = np.asarray(field.free, dtype=bool)
            k = max(2, math.ceil(math.sqrt(self.streamline_seeds)))
            seeds = [tuple(float(c) for c in sc.start)]
            for j in np.linspace(0, ny - 1, k + 2)[1:-1].astype(int):
                for i in np.linspace(0, nx - 1, k + 2)[1:-1].astype(int):
                    if free[j, i] and len(seeds) < self.streamline_seeds:
                        seeds.append(((i + 0.5) * h, (j + 0.5) * h))
            segs = []
            for s in seeds:
                if gen != self._streamline_gen:
                    return  # superseded by a newer field or a toggle: stop spending CPU on it
                path = np.asarray(field.trace(s), dtype=float)
                if len(path) >= 2:
                    segs.append(np.stack([path[:-1], path[1:]], axis=1))
            with self._lock:
                if gen != self._streamline_gen or self._field is not field:
                    return  # superseded
                self.streamline_count = len(segs)
                if not segs:
                    return
                s2 = np.concatenate(segs)
                z = np.full((len(s2), 2, 1), 0.006 * self._L)
                cols = np.broadcast_to(np.array([255, 255, 255], np.uint8), (len(s2), 2, 3)).copy()
                self.server.scene.add_line_segments(
                    "/field/streamlines", np.concatenate([s2, z], axis=2).astype(np.float32), cols,
                    thickness=1.5, thickness_units="screen", visible=self._layer_visible("/field/streamlines"),
                )
        except Exception as exc:  # never kill the server over a decoration
            log.exception("streamlines failed")
            self.set_message(f"streamlines failed: {exc}", "warning")

    # ------------------------------------------------------------------------- view
    def set_classic(self, enabled: bool) -> None:
        """Switch the classic planners on or off (the page's toggle; the same as the checkbox)."""
        enabled = bool(enabled)
        if self.classic_check.value != enabled:
            self.classic_check.value = enabled  # its on_update handler plans or clears
        elif enabled:
            self.classic.update(self._field, self._scenario)
        else:
            self.classic.clear()

    def set_view(self, mode: str) -> None:
        """``"2d"`` (top-down, narrow-FOV camera from high above) or ``"3d"`` (the potential as
        a height surface with the robots riding on it); moves every client's camera."""
        if mode not in ("2d", "3d"):
            raise ValueError(f"view mode {mode!r}; accepted: 2d, 3d")
        with self._lock:
            self._mode = mode
            self.view_button.label = "Top-down view" if mode == "3d" else "3D view"
            if mode == "3d" and self._surface_stale and self._field is not None:
                self._draw_surface()
            self._apply_visibility()
            if self._scenario is not None:
                self._draw_obstacles()
                for key, h in self._markers.items():
                    p = [float(c) for c in getattr(self._scenario, key)]
                    h.position = (*p, self._marker_z(p))
            self._restyle_all()
            self._apply_camera()

    @property
    def view(self) -> str:
        return self._mode

    def camera_pose(self, aspect: float = 1.3) -> dict:
        """The camera pose of the current view for a canvas of ``aspect`` = width / height:
        ``position``, ``look_at`` (3,) [m], ``fov`` [rad] (vertical).  2D: straight down from
        high above with a narrow field of view (viser has no orthographic camera), the whole
        world in view with a 10 % margin; the tiny -y offset fixes which way is up on screen."""
        W, H = self._world
        L = self._L
        cx, cy = W / 2, H / 2
        if self._mode == "2d":
            fov = math.radians(22.0)
            half = 0.55 * max(H, W / max(aspect, 0.2))
            d = half / math.tan(fov / 2)
            return {"position": (cx, cy - 1e-3 * d, d), "look_at": (cx, cy, 0.0), "fov": fov}
        fov = math.radians(45.0)
        return {"position": (cx, cy - 1.25 * L, 1.0 * L), "look_at": (cx, cy, 0.15 * L), "fov": fov}

    def _apply_camera(self) -> None:
        pose = self.camera_pose()
        ic = self.server.initial_camera
        ic.fov = pose["fov"]
        ic.far = max(1000.0, 10 * self._L)
        ic.position = pose["position"]
        ic.look_at = pose["look_at"]
        ic.up = (0.0, 0.0, 1.0)
        for client in list(self.server.get_clients().values()):
            self._camera_to(client)

    def _snap_top_down(self, cam) -> None:
        """Keep the 2D view straight down when "lock top-down" is ticked (viser has no rotation
        lock: left-drag always orbits).  Pan and zoom are kept: the camera returns above its
        look-at point at its current distance.  Tolerance 0.5 deg (VISER.md 2)."""
        if self._mode != "2d" or not self.lock_check.value:
            return
        pos, look = np.asarray(cam.position, float), np.asarray(cam.look_at, float)
        off = pos - look
        d = float(np.linalg.norm(off))
        if d <= 0 or math.degrees(math.acos(min(1.0, max(-1.0, off[2] / d)))) <= 0.5:
            return
        target = np.array([look[0], look[1] - 1e-3 * d, look[2] + d])
        cam.position = target  # moves look_at by the same offset: reset it after
        cam.look_at = look
        cam.up_direction = (0.0, 0.0, 1.0)

    def _camera_to(self, client) -> None:
        try:
            aspect = float(client.camera.aspect) or 1.3
        except Exception:  # noqa: BLE001 - no camera report yet
            aspect = 1.3
        pose = self.camera_pose(aspect if math.isfinite(aspect) and aspect > 0 else 1.3)
        try:
            client.camera.fov = pose["fov"]
            client.camera.position = pose["position"]  # moves look_at too: set it after
            client.camera.look_at = pose["look_at"]
            client.camera.up_direction = (0.0, 0.0, 1.0)
        except Exception:  # a client leaving mid-update
            log.debug("camera update failed", exc_info=True)

    def _z_at(self, pts: np.ndarray, offset: float) -> np.ndarray:
        """Heights (N,) [m] of world points (N, 2): on the surface in 3D, ``offset`` above z=0 in 2D."""
        if self._mode == "3d":
            self._ensure_height()
        if self._mode == "3d" and self._height is not None:
            return bilinear(self._height, pts, self._grid[2]) * self._lift() + offset
        return np.full(len(pts), offset)

    def _marker_z(self, p) -> float:
        return float(self._z_at(np.asarray([p], float), 0.02 * self._L)[0])

    # ------------------------------------------------------------------------- runs
    def begin_runs(self, runs: list[dict]) -> None:
        """Start a comparison: each run ``{"id", "controller", "color", "robot"}`` (optional:
        ``"K"`` raw gain [m^2/s^2] or ``"params"`` holding it, for the energy plot;
        ``"control_names"`` (2,); ``"goal"`` (2,) [m]).  ``push_samples``' ``extra`` may also
        carry ``state_names`` / ``control_names`` (the robot model's), which relabel the plots.
        Replaces any previous runs; creates markers, empty trajectories, legend and plots."""
        with self._lock:
            self.clear_runs()
            colors = cm.distinct_colors([r.get("color") for r in runs])
            goal = np.asarray(getattr(self._scenario, "goal", (0.0, 0.0)), dtype=float)
            start = np.asarray(getattr(self._scenario, "start", (0.0, 0.0)), dtype=float)
            for slot, (spec, col) in enumerate(zip(runs, colors)):
                rid = str(spec["id"])
                if rid in self._runs:
                    raise ValueError(f"run id {rid!r} given twice")
                robot = spec.get("robot", "point")
                names = spec.get("control_names") or (("T_R", "T_L") if robot == "diff-drive" else ("u_x", "u_y"))
                run = RunTrace(
                    id=rid, slot=slot, controller=str(spec.get("controller", rid)), color=col, robot=robot,
                    goal=np.asarray(spec.get("goal", goal), dtype=float),
                    K=raw_gain(spec),
                    control_names=(str(names[0]), str(names[1])),
                )
                self._runs[rid] = run
                self._order.append(rid)
                self._create_marker(run, start, float(getattr(getattr(self._scenario, "robot", None), "theta0", 0.0) or 0.0))
                # an empty trajectory: one zero-length segment, per-vertex colours from the start (VISER 7.1)
                p3 = np.array([*start, self._z_at(start[None], 0.008 * self._L)[0]], np.float32)
                run.chunks[0] = self.server.scene.add_line_segments(
                    f"/runs/{slot}/traj/0", np.stack([p3, p3])[None], np.broadcast_to(col, (1, 2, 3)).copy(),
                    thickness=4.0, thickness_units="screen",
                )
                run.sent[0] = 0
            self._build_plots()
            self._update_legend()
            self._update_metrics()
            self._follow, self._playing, self._t_play = True, False, 0.0
            self._dirty = True

    def _create_marker(self, run: RunTrace, start: np.ndarray, theta0: float) -> None:
        L = self._L
        scene = self.server.scene
        base = f"/runs/{run.slot}/robot"
        z = float(self._z_at(start[None], 0.015 * L)[0])
        run.marker = scene.add_frame(base, show_axes=False, position=(*start, z), wxyz=_wxyz_z(theta0))
        col = tuple(int(c) for c in run.color)
        if run.robot == "diff-drive":
            scene.add_box(f"{base}/body", color=col, dimensions=(0.035 * L, 0.025 * L, 0.012 * L))
            scene.add_icosphere(f"{base}/nose", radius=0.007 * L, color=(255, 255, 255), position=(0.02 * L, 0.0, 0.0))
        else:
            scene.add_icosphere(f"{base}/body", radius=0.013 * L, color=col)

    def push_samples(self, run_id: str, t, states, controls, extra: dict | None = None) -> None:
        """Append a chunk of samples of run ``run_id``: ``t`` (T,) [s], ``states`` (T, n),
        ``controls`` (T, m), ``extra`` {name: (T,)}.  Thread-safe and cheap: the arrays are
        copied and queued; the ticker draws them.  Samples of an unknown run (one cleared by a
        newer comparison while it was finishing) are ignored."""
        t = np.array(t, dtype=float).reshape(-1)
        states = np.array(states, dtype=float).reshape(len(t), -1)
        controls = np.array(controls, dtype=float).reshape(len(t), -1) if controls is not None else np.zeros((len(t), 0))
        ex = {}
        for k in EXTRA_KEYS:
            if extra and k in extra and extra[k] is not None:
                ex[k] = np.array(extra[k], dtype=float).reshape(-1)
                if len(ex[k]) != len(t):
                    raise ValueError(f"extra[{k!r}] has {len(ex[k])} samples, t has {len(t)}")
        if states.shape[1] < 2:
            raise ValueError(f"states must be (T, n>=2) with x, y first; got {states.shape}")
        with self._lock:
            run = self._runs.get(str(run_id))
            if run is None:  # a run of a comparison already cleared, finishing late: ignore
                log.debug("push_samples for unknown run %r ignored", run_id)
                return
            names = (extra or {}).get("control_names")
            if names is not None and len(names) >= 2 and tuple(map(str, names[:2])) != run.control_names:
                run.control_names = (str(names[0]), str(names[1]))
                self._plots_stale = True  # relabel the control plot
                self._dirty = True
            if (extra or {}).get("state_names") is not None:
                run.state_names = tuple(map(str, extra["state_names"]))
                run.reset_derived()
            if len(t):
                run.queue(t, states, controls, ex)
                self._dirty = True

    def finish_run(self, run_id: str, status: str, metrics: dict) -> None:
        """Mark run ``run_id`` done with ``status`` ("reached" | "collided" | "timeout" | ...)
        and its ``metrics`` dict (hpfviz.sim metric names); fills the metrics table."""
        with self._lock:
            run = self._runs.get(str(run_id))
            if run is None:  # cleared meanwhile (a new comparison started): nothing to fill in
                log.debug("finish_run for unknown run %r ignored", run_id)
                return
            run.status = str(status)
            run.metrics = dict(metrics or {})
            self._dirty = True
            self._update_legend()
            self._update_metrics()

    def clear_runs(self) -> None:
        """Remove every run: markers, trajectories, plots, legend and metrics."""
        with self._lock:
            if self._runs:
                self.server.scene.remove_by_name("/runs")
            self._runs.clear()
            self._order.clear()
            for h in self._plots.values():  # kept and reused: removing GUI elements leaves
                h.visible = False  # tombstones in viser's buffer until a client connects
            self._plot_sig = None
            self._follow, self._playing, self._t_play = True, False, 0.0
            self.legend_md.content = "_No runs yet._"
            self.metrics_md.content = ""
            self.time_slider.max = 1.0
            self.time_slider.value = 0.0

    def set_message(self, text: str, level: str = "info") -> None:
        """Status / error banner at the top of the viser panel (``level``: info, warning, error)."""
        colour = {"info": "#555", "warning": "#b36b00", "error": "#c62828"}.get(level, "#555")
        if not text:
            self.message_md.content = ""
            self.message = (level, "")
            return
        label = {"warning": "<b>Warning:</b> ", "error": "<b>Error:</b> "}.get(level, "")
        self.message_md.content = f'<span style="color:{colour}">{label}{html.escape(str(text))}</span>'
        self.message = (level, str(text))

    # --------------------------------------------------------------------- timeline
    def play(self) -> None:
        """Replay the recorded samples from the playhead (from 0 when at the end)."""
        with self._lock:
            tmax = self._tmax()
            if self._follow or self._t_play >= tmax - 1e-9:
                self._t_play = 0.0
            self._follow, self._playing = False, True
            self._last_tick = time.monotonic()
            self._dirty = True

    def pause(self) -> None:
        with self._lock:
            if self._follow:
                self._t_play = self._tmax()
            self._follow, self._playing = False, False
            self._dirty = True

    def live(self) -> None:
        """Follow the newest samples again (the default)."""
        with self._lock:
            self._follow, self._playing = True, False
            self._dirty = True

    def seek(self, t: float) -> None:
        """Show every run as it was at time ``t`` [s] (pauses the replay)."""
        with self._lock:
            self._follow, self._playing = False, False
            self._t_play = float(np.clip(t, 0.0, self._tmax()))
            self._dirty = True

    @property
    def playhead(self) -> float:
        """Time [s] shown now."""
        with self._lock:
            return self._tmax() if self._follow else self._t_play

    def _tmax(self) -> float:
        ts = [r.t[-1] for r in self._runs.values() if len(r.t)]
        ts += [p[0][-1] for r in self._runs.values() for p in r.pending[-1:]]
        return float(max(ts)) if ts else 0.0

    # ------------------------------------------------------------------ flush ticker
    def _server_alive(self) -> bool:
        th = getattr(getattr(self.server, "_websock_server", None), "_server_thread", None)
        return th is None or th.is_alive()

    def _tick_loop(self, period: float) -> None:
        while not self._stop.wait(period):
            if not self._server_alive():  # the session stopped its viser server: nothing to draw into
                self._stop.set()
                break
            try:
                self.flush()
            except Exception:  # keep ticking; a bad sample must not freeze the scene
                log.exception("scene flush failed")

    def flush(self) -> None:
        """Draw what changed since the last flush (the ticker calls this at ``flush_hz``)."""
        with self._lock:
            now = time.monotonic()
            dt, self._last_tick = now - self._last_tick, now
            if not self._dirty and not self._playing:
                return
            self._dirty = False
            if self._plots_stale:
                self._plots_stale = False
                self._plot_sig = None
                self._build_plots()
            for run in self._runs.values():
                self._merge(run)
            tmax = self._tmax()
            if self._playing:
                self._t_play = min(self._t_play + dt * self._speed, tmax)
                if self._t_play >= tmax:
                    self._playing = False
            t_show = tmax if self._follow else self._t_play
            with self.server.atomic():
                for rid in self._order:
                    self._draw_run(self._runs[rid], t_show)
                if abs(self.time_slider.max - max(tmax, 1e-6)) > 1e-9:
                    self.time_slider.max = max(tmax, 0.01)
                v = round(t_show, 2)
                if abs(self.time_slider.value - v) >= 0.01:
                    self.time_slider.value = min(v, self.time_slider.max)
            sig = (round(t_show, 6), tuple(len(r.t) for r in self._runs.values()), self._mode)
            if self._plots and sig != self._plot_sig and (now - self._last_plot >= self.plot_interval or not self._follow):
                self._plot_sig, self._last_plot = sig, now
                self._update_plots(t_show)
            elif self._plots and sig != self._plot_sig:
                self._dirty = True  # plot still owed: come back next tick

    def close(self) -> None:
        """Stop the ticker (the server itself belongs to the caller)."""
        self._stop.set()
        self.classic.gen += 1  # a planning job still running is outdated: it never draws
        if self._ticker is not None and self._ticker is not threading.current_thread():
            self._ticker.join(timeout=2.0)

    # ------------------------------------------------------------------ run drawing
    def _merge(self, run: RunTrace) -> None:
        if run.merge(self.max_samples):
            self._invalidate(run)
        self._derive(run)

    def _derive(self, run: RunTrace) -> None:
        self._ensure_height()
        pot, h = self._potential_filled, (self._grid[2] if self._grid else 1.0)
        run.derive(self._z_at, None if pot is None else (lambda p: bilinear(pot, p, h)), self._L)

    def _rederive_all(self) -> None:
        for r in self._runs.values():
            r.reset_derived()
            self._derive(r)

    def _invalidate(self, run: RunTrace) -> None:
        run.sent = {k: -1 for k in run.sent}
        run.shown = -1

    def _restyle_all(self) -> None:
        """Heights changed (view toggle, new field): recompute z and redraw everything."""
        self._rederive_all()
        for r in self._runs.values():
            self._invalidate(r)
        self._dirty = True
        self.classic.redraw()

    def _draw_run(self, run: RunTrace, t_show: float) -> None:
        T = len(run.t)
        if T == 0 or not run.derived:
            return
        n = int(np.clip(np.searchsorted(run.t, t_show, side="right"), 1, T))
        if n == run.shown:
            return
        xyz = run.derived["xyz"]
        K = self.chunk_segments
        nseg = n - 1
        needed = max(1, -(-nseg // K))
        scene = self.server.scene
        for c in range(max(needed, len(run.chunks))):
            lo, hi = c * K, min((c + 1) * K, nseg)
            count = max(0, hi - lo)
            if run.sent.get(c) == count:
                continue
            h = run.chunks.get(c)
            if count == 0:
                if h is not None:
                    h.visible = False
                run.sent[c] = 0
                continue
            seg = np.stack([xyz[lo:hi], xyz[lo + 1 : hi + 1]], axis=1)  # fresh (count, 2, 3)
            cols = np.broadcast_to(run.color, (count, 2, 3)).copy()
            if h is None:
                run.chunks[c] = scene.add_line_segments(
                    f"/runs/{run.slot}/traj/{c}", seg, cols, thickness=4.0, thickness_units="screen"
                )
            else:
                h.points = seg
                h.colors = cols
                h.visible = True
            run.sent[c] = count
        i = n - 1
        p = run.derived["pos_drawn"][i]
        run.marker.position = (float(p[0]), float(p[1]), float(run.derived["marker_z"][i]))
        if run.robot == "diff-drive":
            run.marker.wxyz = _wxyz_z(float(run.derived["heading"][i]))
        run.shown = n

    # ------------------------------------------------------------------------ plots
    def _build_plots(self) -> None:
        """One uPlot per quantity with one series per run (two per run for the controls).
        Created on the first comparison, then reused: later comparisons reassign ``series``
        and ``data`` together (``server.atomic``), so a long session creates no GUI churn."""
        runs = [self._runs[r] for r in self._order]
        if not runs:
            return
        x0 = np.array([0.0, 1e-3])
        with self._plots_tab, self.server.atomic():
            for key, title in PLOTS:
                series = [vu.Series(label="t [s]")]
                if key == "controls":
                    for r in runs:
                        hexc = cm.to_hex(r.color)
                        series.append(vu.Series(label=f"{r.controller} {r.control_names[0]}", stroke=hexc, width=2))
                        series.append(vu.Series(label=f"{r.controller} {r.control_names[1]}", stroke=hexc, width=1.5,
                                                dash=[6, 4]))
                else:
                    for r in runs:
                        series.append(vu.Series(label=r.controller, stroke=cm.to_hex(r.color), width=2))
                data = (x0,) + tuple(np.zeros(2) for _ in series[1:])
                h = self._plots.get(key)
                if h is None:
                    self._plots[key] = self.server.gui.add_uplot(
                        data=data, series=tuple(series), title=title,
                        scales={"x": vu.Scale(time=False)}, aspect=2.0,
                    )
                else:
                    h.series = tuple(series)
                    h.data = data
                    h.visible = True

    def plot_data(self, t_show: float | None = None) -> dict[str, tuple[np.ndarray, ...]]:
        """What the plots show at playhead ``t_show`` [s]: ``{plot key: (t (M,), y1 (M,), ...)}``
        on a common time grid (M <= plot_points); a run that ended holds its last value."""
        with self._lock:
            if t_show is None:
                t_show = self.playhead
            runs = [self._runs[r] for r in self._order]
            tmax = max(float(t_show), 1e-3)
            counts = [int(np.searchsorted(r.t, t_show, side="right")) for r in runs]
            m = int(min(self.plot_points, max([2] + counts)))
            tg = np.linspace(0.0, tmax, m)
            out: dict[str, list] = {k: [tg] for k, _ in PLOTS}
            for r, n in zip(runs, counts):
                d = r.derived
                for key, _ in PLOTS:
                    cols = ([r.controls[:, 0], r.controls[:, 1]] if key == "controls" and r.controls is not None
                            and r.controls.shape[1] >= 2 else [d.get(key)] if key != "controls" else [None, None])
                    for y in cols:
                        if y is None or n == 0:
                            out[key].append(np.zeros(m))
                        else:
                            yy = np.clip(np.nan_to_num(y[:n], nan=0.0), -PLOT_CLIP, PLOT_CLIP)  # diverging runs
                            out[key].append(np.interp(tg, r.t[:n], yy))
            return {k: tuple(v) for k, v in out.items()}

    def _update_plots(self, t_show: float) -> None:
        data = self.plot_data(t_show)
        for key, h in self._plots.items():
            h.data = data[key]

    # ------------------------------------------------------------------ legend, metrics
    def _update_legend(self) -> None:
        self.legend_md.content = panels.legend_markdown([self._runs[r] for r in self._order])

    def _update_metrics(self) -> None:
        self.metrics_md.content = panels.metrics_html([self._runs[r] for r in self._order])

    # ------------------------------------------------------------------ read-back (tests, S)
    def run_ids(self) -> list[str]:
        with self._lock:
            return list(self._order)

    def run_color(self, run_id: str) -> np.ndarray:
        """The colour (3,) uint8 run ``run_id`` is drawn in."""
        with self._lock:
            return self._runs[str(run_id)].color.copy()

    def run_samples(self, run_id: str) -> int:
        """Samples recorded for run ``run_id`` (after merging queued chunks)."""
        with self._lock:
            return self._runs[str(run_id)].samples
