"""The sensing layer of the lab scene: what a run with a sensor (or in a moving world) knew at
the playhead.

Nodes: ``/sensing/belief`` (the belief as a semi-transparent image over the heat map: unknown
cells grey, seen-free cells a light veil, seen-occupied cells red), ``/sensing/rays`` (the rays of
the scan at the robot's pose, line segments: returns red, misses pale blue), and the field arrows
(``/field/arrows``, redrawn from the run's field frames, so they change at each re-plan).  The
movers' meshes (``/layout/movers/<k>``) are moved to where the movers are at the playhead.  The
Plots tab gains "re-solve time [ms]" (one point per re-plan up to the playhead), and the distance
plot marks every tracked run's re-plans (:meth:`replans`, drawn by :mod:`.plots`).

The layer follows one run, the first of the comparison that has a :class:`SensedTrack`.  Every
drawing is keyed by what it shows (diffs applied, frame index, playhead), so scrubbing back redraws
the earlier belief and field, and an unchanged playhead sends nothing.  The rays are recast at
most ``ray_hz`` times a wall second.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import viser
import viser.uplot as vu

from ...sensing import FREE, OCCUPIED, UNKNOWN
from ..sensedrun import SensedTrack, heading_at
from .state import SceneState

BELIEF_RGBA = {UNKNOWN: (110, 110, 125, 190), FREE: (255, 255, 255, 50), OCCUPIED: (205, 30, 30, 235)}
"""Colours of the belief states (RGBA, uint8)."""
RAY_HIT, RAY_MISS = (220, 40, 40), (120, 170, 230)


def belief_rgba(belief: np.ndarray) -> np.ndarray:
    """The image (ny, nx, 4) uint8 of a belief (ny, nx) (row 0 at y = 0, as the heat map)."""
    lut = np.zeros((3, 4), np.uint8)
    for k, c in BELIEF_RGBA.items():
        lut[k] = c
    return lut[np.asarray(belief, dtype=np.intp)]


class SensingLayer:
    """See the module doc.  ``fields``: the scene's FieldLayers (its arrows are swapped),
    ``layout``: its LayoutLayer (the movers), ``tab``: the Plots tab."""

    def __init__(self, server: viser.ViserServer, state: SceneState, fields, layout, tab, *, ray_hz: float = 5.0):
        self.server = server
        self.state = state
        self.fields = fields
        self.layout = layout
        self.tab = tab
        self.ray_period = 1.0 / ray_hz if ray_hz > 0 else 0.0
        self.tracks: dict[str, SensedTrack] = {}
        self.belief: viser.ImageHandle | None = None
        self.belief_image: np.ndarray | None = None  # the last belief image sent (ny, nx, 4)
        self.rays: viser.LineSegmentsHandle | None = None
        self.latency: viser.GuiUplotHandle | None = None
        self.shown: dict[str, Any] = {}  # what is on screen: see report()
        self._keys: dict[str, Any] = {}
        self._ray_wall = 0.0
        self.owed = False  # rays held back by the throttle: draw again at the next flush

    def add(self, run_id: str, track: SensedTrack) -> None:
        self.tracks[str(run_id)] = track

    def clear(self) -> None:
        """No runs: the belief, rays and latency plot hide, the field's own arrows come back."""
        self.tracks.clear()
        for h in (self.belief, self.rays, self.latency):
            if h is not None:
                h.visible = False
        if self._keys.get("frame") is not None and self.state.field is not None and self.state.grid is not None:
            self.fields.draw_arrows(self.state.field)
        self._keys.clear()
        self.shown = {}
        self.layout.place_movers([(0.0, 0.0)] * len(self.layout.movers))

    def replans(self, t: float, only) -> dict[str, list[float]]:
        """The re-plan times [s] at or before ``t`` of every tracked run whose id is in ``only``
        (the distance plot's re-plan marks)."""
        return {rid: track.replans_until(t)[0] for rid, track in self.tracks.items() if rid in only}

    def replan_count(self) -> int:
        """Re-plans recorded so far by all tracked runs (a change redraws the plots)."""
        return sum(len(track.replan_times) for track in self.tracks.values())

    def focus(self, order: list[str]) -> tuple[str, SensedTrack] | None:
        for rid in order:
            if rid in self.tracks:
                return rid, self.tracks[rid]
        return None

    def draw(self, t_show: float, traces: dict, order: list[str]) -> None:
        """Draw the focused run's belief, field arrows, rays and the movers at ``t_show`` [s]."""
        self.owed = False
        f = self.focus(order)
        if f is None:
            return
        rid, track = f
        trace = traces.get(rid)
        self.layout.place_movers(track.movers_at(t_show))
        self._draw_belief(rid, track, t_show)
        self._draw_frame(rid, track, t_show)
        self._draw_rays(rid, track, trace, t_show)
        self._draw_latency(rid, track, t_show)
        self.shown["run"], self.shown["t"] = rid, float(t_show)

    def _draw_belief(self, rid: str, track: SensedTrack, t: float) -> None:
        if track.shape is None:
            return
        key = (rid, track.diffs_until(t), self.state.mode)
        if key == self._keys.get("belief"):
            return
        self._keys["belief"] = key
        b = track.belief_at(t)
        if b is None:
            return
        ny, nx = b.shape
        h = track.resolution
        counts = np.bincount(b.ravel(), minlength=3)
        self.belief_image = belief_rgba(b)
        self.belief = self.server.scene.add_image(
            "/sensing/belief", self.belief_image, render_width=nx * h, render_height=ny * h, format="png",
            cast_shadow=False, receive_shadow=False,
            position=(nx * h / 2, ny * h / 2, 0.002 * self.state.L), visible=self.state.flat)
        self.shown.update(diffs=key[1], unknown=int(counts[UNKNOWN]), free=int(counts[FREE]),
                          occupied=int(counts[OCCUPIED]), discovered_cells=int(counts[FREE] + counts[OCCUPIED]))

    def _draw_frame(self, rid: str, track: SensedTrack, t: float) -> None:
        fr = track.frame_at(t)
        if fr is None or self.state.grid is None:
            return
        key = (rid, fr[0])
        if key == self._keys.get("frame"):
            return
        self._keys["frame"] = key
        frame = fr[1]
        self.fields.draw_arrow_pairs(frame.tails, frame.heads, frame.stride)
        self.shown.update(field_index=fr[0], field_t=frame.t)

    def _draw_rays(self, rid: str, track: SensedTrack, trace, t: float) -> None:
        if track.lidar is None or trace is None or not len(trace.t) or trace.states is None:
            return
        k = max(0, int(np.searchsorted(trace.t, t, side="right")) - 1)
        key = (rid, k)
        now = time.monotonic()
        if key == self._keys.get("rays"):
            return
        if now - self._ray_wall < self.ray_period:
            self.owed = True
            return
        self._keys["rays"], self._ray_wall = key, now
        names = list(trace.state_names)
        pose = (float(trace.states[k, 0]), float(trace.states[k, 1]), heading_at(names, trace.t, trace.states, k))
        rays = track.rays_at(pose, float(trace.t[k]))
        if rays is None:
            return
        ends, hit = rays
        z = 0.005 * self.state.L
        n = len(ends)
        pts = np.zeros((n, 2, 3), np.float32)
        pts[:, 0, :2], pts[:, 1, :2], pts[:, :, 2] = pose[:2], ends, z
        cols = np.where(hit[:, None, None], np.array(RAY_HIT, np.uint8), np.array(RAY_MISS, np.uint8))
        cols = np.broadcast_to(cols, (n, 2, 3)).astype(np.uint8)
        self.rays = self.server.scene.add_line_segments(
            "/sensing/rays", pts, cols, thickness=1.0, thickness_units="screen", visible=self.state.flat)
        self.shown.update(rays=n, ray_hits=int(hit.sum()), pose=list(pose))

    def _draw_latency(self, rid: str, track: SensedTrack, t: float) -> None:
        times, ms = track.replans_until(t)
        key = (rid, len(times))
        if key == self._keys.get("latency"):
            return
        self._keys["latency"] = key
        x = np.asarray(times if times else [0.0], dtype=float)
        y = np.asarray(ms if ms else [0.0], dtype=float)
        data = (x, y)
        if self.latency is None:
            with self.tab:
                self.latency = self.server.gui.add_uplot(
                    data=data, title="re-solve time [ms] at each re-plan",
                    series=(vu.Series(label="t [s]"),
                            vu.Series(label="re-solve [ms]", stroke="#D55E00", width=0,
                                      points={"show": True, "size": 6, "fill": "#D55E00"})),
                    scales={"x": vu.Scale(time=False)}, aspect=2.0)
        else:
            self.latency.data = data
            self.latency.visible = True
        self.shown["replans"] = len(times)
        self.shown["replan_times"] = [round(v, 4) for v in times]

    def forget_frame(self) -> None:
        """The field layers redrew their own arrows (a new field): draw the run's frame again."""
        self._keys.pop("frame", None)

    def apply_visibility(self) -> None:
        """Belief and rays show in the top-down view only (the 3D surface would hide them)."""
        for h in (self.belief, self.rays):
            if h is not None:
                h.visible = self.state.flat and bool(self.tracks)

    def report(self) -> dict[str, Any]:
        """What the layer shows: ``run``, ``t`` [s], ``diffs``, ``discovered_cells``, ``unknown``,
        ``free``, ``occupied``, ``field_index``, ``field_t``, ``replans``, ``replan_times``,
        ``rays``, ``ray_hits``, ``pose``, ``movers`` (their offsets) -- {} before a sensed run."""
        out = dict(self.shown)
        if out:
            out["movers"] = [[float(c) for c in h.position[:2]] for h in self.layout.movers]
        return out
