"""What the lab keeps of a run whose field changes as it goes (a sensor, or moving obstacles), and
what it answers about such a run at a time t.

:class:`SensedTrack` is filled by the run's thread while it is computed (:meth:`SensedTrack.collect`
after every chunk of steps, :meth:`SensedTrack.watch` after every step) and read by the scene and
the API at any time (one lock):

* the belief changes (``hpfviz.sensing.BeliefDiff``, as the stepper records them) and
  :meth:`belief_at` rebuilds the belief at t from them (``hpfviz.sensing.replay``);
* the re-plans: their times [s] and solve times [ms];
* one :class:`FieldFrame` per field the robot followed (the first at t = 0, then one per re-plan):
  its guidance arrows, at most ``FRAME_ARROWS``, computed once when the field appears; the field
  itself is not kept.  Past ``MAX_FRAMES`` frames every other older frame is dropped.

:func:`belief_payload` is the JSON of ``GET .../runs/{id}/belief?t=``: the belief run-length
encoded, the counts, the re-plans up to t, the arrows of the field followed at t, the rays of the
scan at the robot's pose at t (recomputed against the true world, noise-free) and the movers'
offsets at t.  Pure numpy and the sensing layer; no web or viser code.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..sensing import FREE, OCCUPIED, UNKNOWN, replay
from ..sensing import cast as cast_scan
from .fieldviz import quiver

FRAME_ARROWS = 400
"""Guidance arrows kept per field frame (the scene's default arrow cap)."""
MAX_FRAMES = 256
"""Field frames kept per run; beyond it every other older frame is dropped (the newest stays)."""
STATE_NAMES = {UNKNOWN: "unknown", FREE: "free", OCCUPIED: "occupied"}


@dataclass(frozen=True)
class FieldFrame:
    """The guidance the robot followed from ``t`` [s] on: arrows from ``tails`` to ``heads``
    (N, 2) [m], float32, every ``stride``-th cell.  ``unit_e4``: (N, 4) int32, the arrows
    :meth:`unit_arrows` gives, in units of 1e-4, when they were read back as such (a stored
    run's, rounded as the belief route answers them)."""

    t: float
    tails: np.ndarray
    heads: np.ndarray
    stride: int
    unit_e4: np.ndarray | None = None

    def unit_arrows(self) -> np.ndarray:
        """``(N, 4)``: x, y [m] and the unit direction of each arrow."""
        if self.unit_e4 is not None:
            return self.unit_e4 / 1e4
        d = (self.heads - self.tails).astype(float)
        n = np.hypot(d[:, 0], d[:, 1])
        n[n == 0] = 1.0
        return np.column_stack([self.tails.astype(float), d / n[:, None]])


def field_frame(field, t: float, max_arrows: int = FRAME_ARROWS) -> FieldFrame:
    """The frame of ``field`` (a ``Field``: ``descent`` (ny, nx, 2), ``free``, ``grid``) at ``t``."""
    h = float(field.grid.resolution)
    a, b, stride = quiver(np.asarray(field.descent), np.asarray(field.free, dtype=bool), h, 1, max_arrows)
    return FieldFrame(float(t), np.asarray(a, np.float32), np.asarray(b, np.float32), int(stride))


class SensedTrack:
    """One sensed or moving-world run as it is computed (module doc).  ``shape`` (ny, nx) of the
    belief (None without a sensor), ``resolution`` [m] of its grid, ``lidar`` the run's
    ``LidarSpec`` (None without a sensor), ``world`` its ``WorldGeometry``."""

    def __init__(self, shape: tuple[int, int] | None, resolution: float, lidar=None, world=None):
        self.shape = shape
        self.resolution = float(resolution)
        self.lidar = lidar
        self.world = world
        #: the run had a sensor (a stored run's track may lack its lidar: see sensedhistory)
        self.sensor = lidar is not None
        self.lock = threading.Lock()
        self.diffs: list = []
        self.replan_times: list[float] = []
        self.resolve_ms: list[float] = []
        self.frames: list[FieldFrame] = []
        self._field: object | None = None  # the field of the newest frame
        self._seen = 0  # diffs of the stepper taken so far

    @classmethod
    def for_stepper(cls, st) -> SensedTrack | None:
        """The track of a :class:`hpfviz.sim.sensed.SensedStepper` (None for any other stepper),
        holding its first field and the belief of its first scan."""
        if not hasattr(st, "replan_times") or not hasattr(st, "diffs"):
            return None
        belief = getattr(st, "belief", None)
        grid = st.replanner.field.grid
        shape = None if belief is None else (int(belief.grid.ny), int(belief.grid.nx))
        track = cls(shape, float(grid.resolution), getattr(st, "lidar", None), getattr(st, "world", None))
        track.watch(st)
        track.collect(st)
        return track

    # -- filled by the run's thread ------------------------------------------------------------
    def watch(self, st) -> None:
        """Called after every step: a new field the stepper follows becomes a frame."""
        field = st.replanner.field
        if field is self._field:
            return
        t = st.replan_times[-1] if st.replan_times else 0.0
        frame = field_frame(field, t)
        with self.lock:
            self._field = field
            self.frames.append(frame)
            if len(self.frames) > MAX_FRAMES:
                self.frames = self.frames[:-1][::2] + self.frames[-1:]

    def collect(self, st) -> None:
        """Called after every chunk of steps: the stepper's new diffs and re-plans."""
        with self.lock:
            self.diffs.extend(st.diffs[self._seen:])
            self._seen = len(st.diffs)
            self.replan_times = [float(t) for t in st.replan_times]
            self.resolve_ms = [float(m) for m in st.resolve_ms]

    # -- read by the scene and the API ----------------------------------------------------------
    def diffs_until(self, t: float) -> int:
        """How many belief changes happened at or before ``t`` [s]."""
        with self.lock:
            return sum(1 for d in self.diffs if d.t <= t + 1e-9)

    def belief_at(self, t: float) -> np.ndarray | None:
        """The belief ``(ny, nx)`` uint8 (UNKNOWN / FREE / OCCUPIED) at ``t`` [s]; None without a sensor."""
        if self.shape is None:
            return None
        with self.lock:
            diffs = list(self.diffs)
        return replay(self.shape, diffs, until=float(t) + 1e-9)

    def frame_at(self, t: float) -> tuple[int, FieldFrame] | None:
        """``(index, frame)`` of the field followed at ``t`` [s] (the newest frame not after t)."""
        with self.lock:
            frames = list(self.frames)
        k = -1
        for i, f in enumerate(frames):
            if f.t <= t + 1e-9:
                k = i
        return None if k < 0 else (k, frames[k])

    def replans_until(self, t: float) -> tuple[list[float], list[float]]:
        """The re-plan times [s] and solve times [ms] at or before ``t``."""
        with self.lock:
            pairs = [(a, b) for a, b in zip(self.replan_times, self.resolve_ms, strict=False) if a <= t + 1e-9]
        return [a for a, _ in pairs], [b for _, b in pairs]

    def summary(self) -> dict[str, Any]:
        """``{"replan_times", "resolve_ms", "sensor", "belief_shape"}`` (the run JSON's ``sensing``)."""
        with self.lock:
            return {"replan_times": list(self.replan_times), "resolve_ms": list(self.resolve_ms),
                    "sensor": self.sensor,
                    "belief_shape": None if self.shape is None else list(self.shape)}

    def rays_at(self, pose: tuple[float, float, float], t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The scan from ``pose`` (x, y, heading) at ``t`` against the true world, noise-free:
        ``(endpoints (n, 2) [m], hit (n,) bool)``; None without a sensor."""
        if self.lidar is None or self.world is None:
            return None
        spec = replace(self.lidar, noise_std=0.0)
        scan = cast_scan(spec, pose, self.world, None, float(t))
        return np.asarray(scan.endpoints, dtype=float), np.asarray(scan.hit, dtype=bool)

    def movers_at(self, t: float) -> list[tuple[float, float]]:
        """The offset (dx, dy) [m] of every mover at ``t`` [s] from where it is drawn."""
        movers = getattr(self.world, "movers", ()) or ()
        return [tuple(float(v) for v in m.offset_at(t)) for m in movers]  # type: ignore[misc]


def rle(cells: np.ndarray) -> list[int]:
    """Run-length code of a flat array: ``[value, count, value, count, ...]`` (row-major)."""
    a = np.asarray(cells).ravel()
    if a.size == 0:
        return []
    cut = np.flatnonzero(a[1:] != a[:-1]) + 1
    starts = np.concatenate([[0], cut])
    counts = np.diff(np.concatenate([starts, [a.size]]))
    out = np.empty(2 * len(starts), dtype=np.int64)
    out[0::2], out[1::2] = a[starts], counts
    return out.tolist()


def unrle(code: list[int], size: int) -> np.ndarray:
    """The flat array ``rle`` coded (``size`` cells)."""
    vals, counts = np.asarray(code[0::2], dtype=np.uint8), np.asarray(code[1::2], dtype=np.int64)
    out = np.repeat(vals, counts)
    if out.size != size:
        raise ValueError(f"run-length code covers {out.size} cells, expected {size}")
    return out


def heading_at(names: list[str], t: np.ndarray, states: np.ndarray, k: int) -> float:
    """The heading [rad] of sample ``k``: ``theta`` when the state has it, else the direction of
    motion from the neighbouring samples (0 at rest)."""
    if "theta" in names:
        return float(states[k, names.index("theta")])
    a, b = max(0, k - 1), min(len(t) - 1, k + 1)
    d = states[b, :2] - states[a, :2]
    return math.atan2(float(d[1]), float(d[0])) if float(np.hypot(d[0], d[1])) > 0 else 0.0


def belief_payload(track: SensedTrack, t: float, trajectory: tuple[np.ndarray, np.ndarray, list[str]] | None
                   ) -> dict[str, Any]:
    """The JSON of ``GET .../belief?t=`` for ``track`` at ``t`` [s]; ``trajectory`` ``(t (T,),
    states (T, n), state names)`` places the robot (and its scan) at t."""
    out: dict[str, Any] = {"t": float(t), "resolution": track.resolution, "encoding": "rle",
                           "states": {str(k): v for k, v in STATE_NAMES.items()}}
    belief = track.belief_at(t)
    if belief is None:
        out.update(shape=None, cells=None, counts=None)
    else:
        counts = np.bincount(belief.ravel(), minlength=3)
        out.update(shape=list(belief.shape), cells=rle(belief),
                   counts={STATE_NAMES[k]: int(counts[k]) for k in (UNKNOWN, FREE, OCCUPIED)})
        out["discovered_cells"] = int(counts[FREE] + counts[OCCUPIED])
    times, ms = track.replans_until(t)
    out.update(replan_times=times, resolve_ms=ms)
    fr = track.frame_at(t)
    out["field"] = None if fr is None else {
        "index": fr[0], "t": fr[1].t, "stride": fr[1].stride,
        "arrows": np.round(fr[1].unit_arrows(), 4).tolist()}
    out["rays"] = None
    if trajectory is not None and len(trajectory[0]):
        ts, states, names = trajectory
        k = max(0, int(np.searchsorted(ts, t, side="right")) - 1)
        pose = (float(states[k, 0]), float(states[k, 1]), heading_at(names, ts, states, k))
        rays = track.rays_at(pose, float(ts[k]))
        out["pose"] = list(pose)
        if rays is not None:
            ends, hit = rays
            out["rays"] = {"origin": [pose[0], pose[1]], "endpoints": np.round(ends, 3).tolist(),
                           "hit": hit.astype(int).tolist()}
    out["movers"] = [list(o) for o in track.movers_at(t)]
    return out
