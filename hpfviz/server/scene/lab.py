"""The facade of the lab scene: :class:`LabScene`, what the session code calls.

Locking: one ``threading.RLock``, :attr:`LabScene.lock`, owned here.  The parts never lock: the
facade takes the lock around its calls into them, and the background jobs (the flush ticker,
the streamlines, the classic planners) compute off the lock and take it to draw.  Only the
layer-visibility toggles and the banner stay off it (they just assign handle properties, and
viser's handle setters are thread-safe), and ``push_samples``, which queues its copies in a
deque that the next frame takes under the lock.  viser calls the GUI and drag handlers on its worker
threads, concurrently and in any order.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
import viser

from ..classic import ClassicOverlay
from .camera import CameraRig, camera_pose
from .field_layers import FieldLayers, filled_potential
from .gui import LabPanel, wire_panel
from .layout import LayoutLayer
from .live import LiveRobotLayer
from .plots import PlotPanel, plot_data
from .runs import RunLayer, chunk_arrays
from .sensing import SensingLayer
from .state import SceneState
from .timeline import Timeline

log = logging.getLogger(__name__)

IDLE_PERIOD_S = 0.05
"""The frame ticker of a scene with nothing to draw looks again after this long [s]."""

CAMERA_SETTLE_S = 1.0
"""A new client's first camera reports can still carry viser's default pose: the top-down lock
ignores them for this long [s] after the client connected."""


class LabScene:
    """Everything the lab shows in viser for one session's ``ViserServer``.

    ``server``: the session's ViserServer.  ``max_arrows``: cap on guidance arrows.
    ``flush_hz``: frame rate of the background ticker, which moves the robot markers (0
    disables it; call :meth:`flush` yourself).  ``trail_hz``: most trajectory and timeline-slider
    redraws per second while live (a trajectory re-sends its growing chunk, far more bytes than a
    marker's pose; 0: every frame); a seek draws them at once.
    ``chunk_segments``: K, trajectory segments per line-segments node (each frame re-sends at
    most one chunk per run).  ``plot_points``: samples per uPlot series (resampled);
    ``plot_hz``: most plot redraws per second while live.  ``max_samples``: per-run history cap
    (older samples are thinned 2:1 beyond it).  ``streamline_seeds``: paths drawn as streamlines.
    ``dock_panel``: dock viser's control panel on the right so it never covers the scene.

    Callbacks: ``on_edit({"start": [x, y]})`` / ``on_edit({"goal": [x, y]})`` when a marker drag
    ends, ``on_classic(payload)`` with the classic planners' paths (both from worker threads).

    Session calls: :meth:`set_layout`, :meth:`set_field`, :meth:`begin_runs`,
    :meth:`push_samples`, :meth:`finish_run`, :meth:`clear_runs`, :meth:`set_message`,
:meth:`set_classic`, :meth:`set_live`, :meth:`set_feed`, :meth:`close`.  Timeline and view: :meth:`play`,
    :meth:`pause`,
    :meth:`live`, :meth:`seek`, :attr:`playhead` [s], :meth:`set_view` ("2d" | "3d"),
    :attr:`view`, :meth:`camera_pose`, :meth:`flush`.  Read-back: ``arrow_count``,
    ``arrow_stride`` [cells], ``streamline_count``, ``heatmap_rgb`` (ny, nx, 3) uint8 (last heat
    map sent), ``message`` ((level, text) of the banner), :meth:`plot_data`, :meth:`run_ids`,
    :meth:`run_color`, :meth:`run_samples`; the GUI handles of :class:`LabPanel` (``legend_md``,
    ``metrics_md``, ``message_md``, ``time_slider``, ``view_button``, ...).  The parts:
    ``layout``, ``fields``, ``runs``, ``plots``, ``timeline``, ``camera``, ``panel``, ``classic``,
    ``sensing`` (a sensed run's belief, field frames, rays and movers at the playhead: a chunk's
    ``extra["sensing"]`` hands the scene the run's track), ``live_robot``."""

    def __init__(
        self,
        server: viser.ViserServer,
        *,
        max_arrows: int = 400,
        flush_hz: float = 60.0,
        trail_hz: float = 12.0,
        chunk_segments: int = 256,
        plot_points: int = 400,
        plot_hz: float = 2.0,
        max_samples: int = 100_000,
        streamline_seeds: int = 12,
        dock_panel: bool = True,
    ):
        self.server = server
        self.on_edit: Callable[[dict], Any] | None = None
        self.on_classic: Callable[[dict], Any] | None = None  # the classic planners' paths, for the page
        self.lock = threading.RLock()
        self.message: tuple[str, str] = ("info", "")
        self._dirty = False  # something to draw at the next flush
        self._trail_interval = 1.0 / trail_hz if trail_hz > 0 else 0.0
        self._last_trail = -float("inf")  # monotonic time of the last trajectory redraw
        self._feed: Callable[[], Any] | None = None
        self._slider_at: tuple[float, float] | None = None  # (t_show, tmax) the slider shows
        self._inbox: deque[tuple] = deque()  # pushed chunks not handed to the runs layer yet

        self.state = state = SceneState()
        self.panel = p = LabPanel(server, dock=dock_panel)
        self.fields = FieldLayers(server, state, p, max_arrows=max_arrows, streamline_seeds=streamline_seeds)
        self.layout = LayoutLayer(server, state, self._marker_z, self._on_drag_end)
        self.runs = RunLayer(server, state, self.fields.z_at, self.fields.potential_at,
                             chunk_segments=chunk_segments, max_samples=max_samples)
        self.plots = PlotPanel(server, p.plots_tab, plot_points=plot_points,
                               interval=1.0 / plot_hz if plot_hz > 0 else 0.0)
        self.timeline = Timeline(p.time_slider)
        self.sensing = SensingLayer(server, state, self.fields, self.layout, p.plots_tab)
        self.camera = CameraRig(server, state, p.lock_check)
        self.live_robot = LiveRobotLayer(server, state, self.fields.z_at)
        self.classic = ClassicOverlay(self)  # the "classic planners" toggle (hpfviz/server/classic.py)

        self.message_md, self.legend_md, self.metrics_md, self.classic_md = (
            p.message_md, p.legend_md, p.metrics_md, p.classic_md)
        self.timeline_buttons, self.time_slider, self.speed_dropdown = (
            p.timeline_buttons, p.time_slider, p.speed_dropdown)
        self.view_button, self.lock_check, self.heatmap_check, self.scale_dropdown = (
            p.view_button, p.lock_check, p.heatmap_check, p.scale_dropdown)
        self.arrows_check, self.spacing_slider, self.streamlines_check = (
            p.arrows_check, p.spacing_slider, p.streamlines_check)
        self.classic_check, self.surface_slider = p.classic_check, p.surface_slider
        wire_panel(self)

        @server.on_client_connect
        def _(client) -> None:  # fit the view to this client's canvas
            connected = time.monotonic()
            with self.lock:
                self.camera.to_client(client)

            @client.camera.on_update
            def _(cam) -> None:
                settled = time.monotonic() - connected > CAMERA_SETTLE_S
                with self.lock:
                    self.camera.refit(client, cam, settled)  # the canvas changed shape
                if settled:
                    self.camera.snap_top_down(cam)

        @server.on_client_disconnect
        def _(client) -> None:
            with self.lock:
                self.camera.forget(client)

        self._stop = threading.Event()
        self._ticker = None
        if flush_hz > 0:
            self._ticker = threading.Thread(
                target=self._tick_loop, args=(1.0 / flush_hz,), name="hpfviz-scene-ticker", daemon=True
            )
            self._ticker.start()

    # ------------------------------------------------------------------------- GUI
    def set_message(self, text: str, level: str = "info") -> None:
        """Status / error banner at the top of the viser panel (``level``: info, warning, error)."""
        self.panel.show_message(text, level)
        self.message = (level, str(text) if text else "")

    # ----------------------------------------------------------------------- layout
    def set_layout(self, scenario) -> None:
        """World outline, obstacles (one extruded mesh), start/goal markers; camera top-down.

        ``scenario`` is duck-typed: ``world.width/height`` [m], ``start``, ``goal`` (x, y) [m] and
        either ``shapes()`` (hpfviz.field.geometry shapes) or ``obstacles`` (rect/circle/polygon)."""
        W, H = float(scenario.world.width), float(scenario.world.height)
        with self.lock:
            st = self.state
            st.scenario = scenario
            resized = st.world != (W, H)
            st.world = (W, H)
            self.layout.draw(scenario)
            if resized or st.grid is None:
                self.camera.apply()
            self._dirty = True

    def _marker_z(self, p) -> float:
        with self.lock:  # also called from a drag, off the lock: the heights may be filled here
            return float(self.fields.z_at(np.asarray([p], float), 0.02 * self.state.L)[0])

    def _on_drag_end(self, key: str, p: list[float]) -> None:
        self._emit_edit({key: p})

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
        streamlines (if ticked), and the 3D height surface; the layout of ``scenario`` too when it
        is not the one on screen (an edit's: after the arrows, which are sent at once).

        ``field``: ``potential`` (ny, nx) (NaN outside free space), ``descent`` (ny, nx, 2) =
        -grad V [1/m], ``free`` (ny, nx) bool, ``grid`` with ``nx, ny, resolution`` [m], and
        optionally ``trace(start) -> (M, 2)`` (eq. 2) for streamlines."""
        g = field.grid
        nx, ny, h = int(g.nx), int(g.ny), float(g.resolution)
        st, fl = self.state, self.fields
        W, H = float(scenario.world.width), float(scenario.world.height)
        with self.lock:
            new_layout = st.scenario is not scenario
            if new_layout and (st.world != (W, H) or st.grid is None):
                self.set_layout(scenario)  # a new world: its size places the arrows and the camera
                new_layout = False
            st.field = field
            if st.grid != (nx, ny, h):
                self.spacing_slider.max = max(2, max(nx, ny) // 4)
            st.grid = (nx, ny, h)
            fl.draw_arrows(field)  # first: an edit's new arrows are what the user waits for
            self.sensing.forget_frame()
            self.server.flush()  # ... so they leave now, not after the heat map and viser's send window
            if new_layout:  # an edit in the same world: its obstacles right after the arrows
                self.set_layout(scenario)
            fl.draw_heatmap(field)
            fl.surface_stale = True
            eager = not st.flat or bool(self.runs.traces)
            if not eager:  # 2D, no runs: nothing reads the heights now; they are filled on first use
                fl.forget_heights()
        if eager:
            filled = filled_potential(field)  # off the lock: pushes go on meanwhile
        with self.lock:
            if st.field is not field:
                return  # a newer field arrived meanwhile; it draws the rest
            if eager:
                fl.set_heights(field, filled)
            if not st.flat:
                fl.draw_surface()
            self._restyle_all()  # energy (K V) and the heights depend on the field
        if self.streamlines_check.value:
            self.start_streamlines()
        if self.classic_check.value:
            self.classic.update(field, scenario)

    def redraw_colours(self) -> None:
        """The colour scale changed: heat map, heights, surface and runs follow it."""
        with self.lock:
            fl = self.fields
            if self.state.field is not None:
                fl.rescale()
                fl.draw_heatmap(self.state.field)
                fl.surface_stale = True
                if not self.state.flat:
                    fl.draw_surface()
                self._restyle_all()

    def redraw_arrows(self) -> None:
        """The arrow spacing changed."""
        with self.lock:
            if self.state.field is not None:
                self.fields.draw_arrows(self.state.field)
                self.sensing.forget_frame()
                self._dirty = True

    def redraw_surface(self) -> None:
        """The surface height changed: the surface (in 3D) and everything riding on it."""
        with self.lock:
            self.fields.surface_stale = True
            if self.state.field is not None and not self.state.flat:
                self.fields.draw_surface()
            self._restyle_all()

    def _restyle_all(self) -> None:
        """Heights changed (view toggle, new field): recompute z and redraw every run."""
        self.runs.rederive()
        self._dirty = True
        self.classic.redraw()

    def start_streamlines(self) -> None:
        """Trace the current field's streamlines in the background (a newer call supersedes)."""
        with self.lock:
            field, sc = self.state.field, self.state.scenario
            if field is None or not hasattr(field, "trace"):
                return
            self.fields.streamline_gen += 1
            gen = self.fields.streamline_gen
        threading.Thread(target=self._streamlines_job, args=(field, sc, gen), daemon=True,
                         name="hpfviz-streamlines").start()

    def _streamlines_job(self, field, sc, gen: int) -> None:
        try:
            segs = self.fields.trace_streamlines(field, sc, gen)
            if segs is None:
                return
            with self.lock:
                if gen != self.fields.streamline_gen or self.state.field is not field:
                    return  # superseded
                self.fields.draw_streamlines(segs)
        except Exception as exc:  # never kill the server over a decoration
            log.exception("streamlines failed")
            self.set_message(f"streamlines failed: {exc}", "warning")

    # ------------------------------------------------------------------------- view
    def set_speed(self, speed: float) -> None:
        """Replay speed: simulated seconds per wall-clock second."""
        with self.lock:
            self.timeline.speed = float(speed)

    def set_classic(self, enabled: bool) -> None:
        """Switch the classic planners on or off (the page's toggle; the same as the checkbox)."""
        enabled = bool(enabled)
        if self.classic_check.value != enabled:
            # its on_update handler plans or clears; viser's setter takes a wider type than its
            # getter, which mypy reads as a read-only property
            self.classic_check.value = enabled  # type: ignore[misc]
        elif enabled:
            self.classic.update(self.state.field, self.state.scenario)
        else:
            self.classic.clear()

    def set_view(self, mode: str) -> None:
        """``"2d"`` (top-down, narrow-FOV camera from high above) or ``"3d"`` (the potential as
        a height surface with the robots riding on it); moves every client's camera."""
        if mode not in ("2d", "3d"):
            raise ValueError(f"view mode {mode!r}; accepted: 2d, 3d")
        with self.lock:
            st = self.state
            st.mode = mode
            self.view_button.label = "Top-down view" if mode == "3d" else "3D view"
            if mode == "3d" and self.fields.surface_stale and st.field is not None:
                self.fields.draw_surface()
            self.fields.apply_visibility()
            self.sensing.apply_visibility()
            if st.scenario is not None:
                self.layout.draw_obstacles()
                self.layout.lift_markers()
            self._restyle_all()
            self.camera.apply()

    @property
    def view(self) -> str:
        return self.state.mode

    def camera_pose(self, aspect: float = 1.3) -> dict:
        """See :func:`hpfviz.server.scene.camera.camera_pose` (for the current view)."""
        return camera_pose(self.state, aspect)

    # ------------------------------------------------------------------------- runs
    def begin_runs(self, runs: list[dict]) -> None:
        """Start a comparison: each run ``{"id", "controller", "color", "robot"}`` (optional:
        ``"K"`` raw gain [m^2/s^2] or ``"params"`` holding it, for the energy plot;
        ``"control_names"`` (2,); ``"goal"`` (2,) [m]).  ``push_samples``' ``extra`` may also
        carry ``state_names`` / ``control_names`` (the robot model's), which relabel the plots.
        Replaces any previous runs; creates markers, empty trajectories, legend and plots."""
        with self.lock:
            self.clear_runs()
            self.runs.begin(runs)
            self.plots.build(self.runs.in_order())
            self.panel.show_runs(self.runs.in_order())
            self.timeline.reset()
            self._dirty = True

    def set_feed(self, feed: Callable[[], Any] | None) -> None:
        """``feed()`` is called at the start of every frame, off the scene's lock, to hand in the
        samples due by then (:meth:`push_samples`), so every frame shows the robots where the
        playback clock has them; None: no feed."""
        self._feed = feed

    def push_samples(self, run_id: str, t, states, controls, extra: dict | None = None) -> None:
        """Append a chunk of samples of run ``run_id``: ``t`` (T,) [s], ``states`` (T, n),
        ``controls`` (T, m), ``extra`` {name: (T,)}.  Thread-safe and cheap: the arrays are
        copied and queued; the ticker draws them.  Samples of an unknown run (one cleared by a
        newer comparison while it was finishing) are ignored."""
        # no lock: the simulation threads never wait for a frame being drawn; the frame (or a
        # read-back) hands the queued chunks on, under the lock, in the order they came
        self._inbox.append((run_id, *chunk_arrays(t, states, controls, extra), extra))
        self._dirty = True

    def _take_inbox(self) -> None:
        """Hand every queued chunk to the runs layer (under the lock)."""
        while self._inbox:
            run_id, t, states, controls, ex, extra = self._inbox.popleft()
            track = extra.get("sensing") if extra else None
            if track is not None and run_id in self.runs.traces:
                self.sensing.add(run_id, track)
                self.plots.stale = run_id not in self.plots.marked or self.plots.stale  # its re-plan marks
            changed, relabel = self.runs.push(run_id, t, states, controls, ex, extra)
            if relabel:
                self.plots.stale = True  # relabel the control plot
            if changed:
                self._dirty = True

    def finish_run(self, run_id: str, status: str, metrics: dict) -> None:
        """Mark run ``run_id`` done with ``status`` ("reached" | "collided" | "timeout" | ...)
        and its ``metrics`` dict (hpfviz.sim metric names); fills the metrics table."""
        with self.lock:
            self._take_inbox()  # its last samples first
            if self.runs.finish(run_id, status, metrics):
                self._dirty = True
                self.panel.show_runs(self.runs.in_order())

    def clear_runs(self) -> None:
        """Remove every run: markers, trajectories, plots, legend and metrics."""
        with self.lock:
            self._take_inbox()
            self.runs.clear()
            self.sensing.clear()
            self.plots.hide()
            self.timeline.reset()
            self.panel.show_runs([])
            self.timeline.clear_slider()

    def set_live(self, pose: tuple[float, float, float], trail) -> None:
        """Show the robot driven from outside the lab at ``pose`` (x, y [m], heading [rad]) with
        its ``trail`` (N, 2) [m] (:mod:`.live`; the session throttles the calls)."""
        with self.lock:
            self.live_robot.draw(pose, trail)

    # --------------------------------------------------------------------- timeline
    def play(self) -> None:
        """Replay the recorded samples from the playhead (from 0 when at the end)."""
        with self.lock:
            self._take_inbox()
            self.timeline.play(self.runs.tmax())
            self._dirty = True

    def pause(self) -> None:
        with self.lock:
            self._take_inbox()
            self.timeline.pause(self.runs.tmax())
            self._dirty = True

    def live(self) -> None:
        """Follow the newest samples again (the default)."""
        with self.lock:
            self.timeline.live()
            self._dirty = True

    def seek(self, t: float) -> None:
        """Show every run as it was at time ``t`` [s] (pauses the replay)."""
        with self.lock:
            self._take_inbox()
            self.timeline.seek(t, self.runs.tmax())
            self._dirty = True

    @property
    def playhead(self) -> float:
        """Time [s] shown now."""
        with self.lock:
            self._take_inbox()
            return self.timeline.playhead(self.runs.tmax())

    # ------------------------------------------------------------------ flush ticker
    def _server_alive(self) -> bool:
        th = getattr(getattr(self.server, "_websock_server", None), "_server_thread", None)
        return th is None or th.is_alive()

    def _tick_loop(self, period: float) -> None:
        due, busy = time.monotonic(), False
        while True:
            # a fixed frame rate while something moves (the time a frame took is not added to the
            # wait); an idle scene looks again at IDLE_PERIOD_S, so idle sessions cost little
            due += period if busy else max(period, IDLE_PERIOD_S)
            now = time.monotonic()
            if due < now - period:  # fell behind (a busy machine): skip the frames missed
                due = now
            if self._stop.wait(max(0.0, due - now)):
                break
            if not self._server_alive():  # the session stopped its viser server: nothing to draw into
                self._stop.set()
                break
            try:
                feed = self._feed
                if feed is not None:
                    feed()
                busy = self._draw(throttled=True)
            except Exception:  # keep ticking; a bad sample must not freeze the scene
                log.exception("scene flush failed")

    def flush(self) -> None:
        """Draw everything that changed since the last flush (what the ticker does, unthrottled)."""
        self._draw(throttled=False)

    def _draw(self, throttled: bool) -> bool:
        """Draw what changed since the last flush (the ticker calls this at ``flush_hz``).

        viser coalesces updates of one node and sends only the newest, so the growing
        trajectories, markers, timeline and plots are drawn here at a steady pace, from the
        newest state, rather than on every pushed chunk.  Every robot's marker moves in one
        ``server.atomic()`` batch, so all of them reach a client in one websocket message per
        frame; the trajectories and the slider follow at most ``trail_hz`` times a second while
        live or replaying (``throttled``; every frame otherwise, and after a seek).  False when
        there was nothing to draw."""
        with self.lock:
            tl, runs = self.timeline, self.runs
            now = time.monotonic()
            dt = tl.tick(now)
            if not self._dirty and not tl.playing:
                return False
            self._dirty = False  # before taking the inbox: a chunk pushed meanwhile sets it again
            self._take_inbox()
            if self.plots.stale:
                self.plots.stale = False
                self.plots.sig = None
                self.plots.build(runs.in_order(), list(self.sensing.tracks))
            runs.merge()
            tmax = runs.tmax()
            t_show = tl.advance(dt, tmax)
            moving = tl.follow or tl.playing  # else the playhead was put somewhere: draw it all now
            trails = not throttled or not moving or now - self._last_trail >= self._trail_interval
            with self.server.atomic():
                behind = runs.draw(t_show, trails)
                self.sensing.draw(t_show, runs.traces, runs.order)
                if trails:
                    self._last_trail = now
                    tl.show(t_show, tmax)
                    self._slider_at = (t_show, tmax)
                elif behind or self._slider_at != (t_show, tmax):
                    self._dirty = True  # trajectories or the slider owed: a later frame draws them
            if self.sensing.owed:
                self._dirty = True
            sig = (round(t_show, 6), tuple(len(r.t) for r in runs.traces.values()), self.state.mode,
                   self.sensing.replan_count())
            marks = partial(self.sensing.replans, t_show, self.plots.marked)
            if self.plots.refresh(runs.in_order, t_show, sig, now, tl.follow, marks):
                self._dirty = True  # plot still owed: come back next tick
            return True

    def close(self) -> None:
        """Stop the ticker (the server itself belongs to the caller)."""
        self._stop.set()
        self.classic.gen += 1  # a planning job still running is outdated: it never draws
        if self._ticker is not None and self._ticker is not threading.current_thread():
            self._ticker.join(timeout=2.0)

    # ------------------------------------------------------------------ read-back
    def plot_data(self, t_show: float | None = None) -> dict[str, tuple[np.ndarray, ...]]:
        """What the plots show at playhead ``t_show`` [s] (default: now); see
        :func:`hpfviz.server.scene.plots.plot_data`."""
        with self.lock:
            self._take_inbox()
            if t_show is None:
                t_show = self.playhead
            return plot_data(self.runs.in_order(), t_show, self.plots.plot_points,
                             self.sensing.replans(t_show, self.plots.marked))

    def run_ids(self) -> list[str]:
        with self.lock:
            return list(self.runs.order)

    def run_color(self, run_id: str) -> np.ndarray:
        """The colour (3,) uint8 run ``run_id`` is drawn in."""
        with self.lock:
            return self.runs.traces[str(run_id)].color.copy()

    def run_samples(self, run_id: str) -> int:
        """Samples recorded for run ``run_id`` (after merging queued chunks)."""
        with self.lock:
            self._take_inbox()
            return self.runs.traces[str(run_id)].samples

    @property
    def arrow_count(self) -> int:
        return self.fields.arrow_count

    @property
    def arrow_stride(self) -> int:
        """Spacing [cells] of the arrows on screen."""
        return self.fields.arrow_stride

    @property
    def streamline_count(self) -> int:
        return self.fields.streamline_count

    @property
    def heatmap_rgb(self) -> np.ndarray | None:
        """The last heat map sent, (ny, nx, 3) uint8."""
        return self.fields.heatmap_rgb
