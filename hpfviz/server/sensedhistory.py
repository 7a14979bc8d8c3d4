"""A sensed or moving-world lab run's :class:`~hpfviz.server.sensedrun.SensedTrack` as the
database keeps it (``runs.history``), so that ``GET .../runs/{id}/belief?t=`` answers after a
restart as it did before.

What is stored (one ``.npz``, compressed, no pickles):

* the re-plan times [s] and solve times [ms], float64 (exact);
* the belief changes: their times (float64), their sizes, their cells' flat indices
  delta-coded (int32: consecutive indices of one change differ by small positive steps, which
  compress well) and the new states (uint8);
* the field frames: time, stride and arrows ``[x, y, ux, uy]`` as the route answers them
  (rounded to 1e-4, so stored as integers of 1e-4): ux, uy as int16; x, y as the arrow's cell
  (delta-coded) and the residual from where ``fieldviz.quiver`` puts an arrow of that direction
  on that cell (mostly 0 or +-1).  Exact for any arrows; compact for the quiver's.

Not stored: the lidar and the true world (they are rebuilt from the scenario revision the run ran
on, see :func:`decode_track`), and the fields themselves (never kept).

The blob is capped at :data:`MAX_HISTORY_BYTES`.  Beyond it the field frames are thinned 2:1
(older ones first, as :data:`~hpfviz.server.sensedrun.MAX_FRAMES` does; the newest stays) until
it fits; a history whose belief changes alone do not fit is not stored (``None``).
"""

from __future__ import annotations

import io
import json
from typing import Any

import numpy as np

from ..sensing import BeliefDiff
from .fieldviz import ARROW_LENGTH
from .sensedrun import FieldFrame, SensedTrack

MAX_HISTORY_BYTES = 1 << 20
"""Bytes of one run's stored history at most (1 MiB)."""
FORMAT = 1
#: arrows are answered rounded to this many decimals (``belief_payload``)
ARROW_SCALE = 1e4


def _arrow_ints(frames: list[FieldFrame]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(arrows per frame (F,), x, y in 1e-4 m (A, 2) int64, ux, uy in 1e-4 (A, 2) int64)``."""
    counts = np.array([len(f.tails) for f in frames], dtype=np.int64)
    if not frames or not counts.sum():
        return counts, np.zeros((0, 2), np.int64), np.zeros((0, 2), np.int64)
    a = np.concatenate([np.round(f.unit_arrows(), 4) for f in frames])
    k = np.rint(a * ARROW_SCALE).astype(np.int64)
    return counts, k[:, :2], k[:, 2:]


def _predict(cells: np.ndarray, u: np.ndarray, length: np.ndarray, h: float) -> np.ndarray:
    """x, y in 1e-4 m of arrows centred on ``cells`` (A, 2) (column, row) with directions ``u``
    (A, 2) in 1e-4 and lengths ``length`` (A,) [m], as ``fieldviz.quiver`` lays them out: the
    stored arrows differ from it by a residual of about one unit (u is rounded)."""
    tails = (cells + 0.5) * h - 0.5 * length[:, None] * (u / ARROW_SCALE)
    return np.rint(tails * ARROW_SCALE).astype(np.int64)


def _lengths(counts: np.ndarray, strides: np.ndarray, h: float) -> np.ndarray:
    return np.repeat(ARROW_LENGTH * strides.astype(np.float64) * h, counts)


def _pack(track: SensedTrack, frames: list[FieldFrame], diffs: list) -> bytes:
    counts, xy, u = _arrow_ints(frames)
    h = track.resolution
    strides = np.array([f.stride for f in frames], dtype=np.int64)
    length = _lengths(counts, strides, h)
    cells = np.floor((xy / ARROW_SCALE + 0.5 * length[:, None] * (u / ARROW_SCALE)) / h).astype(np.int64)
    residual = xy - _predict(cells, u, length, h)
    n = np.array([len(d.indices) for d in diffs], dtype=np.int64)
    idx = (np.concatenate([np.asarray(d.indices, np.int64) for d in diffs]) if diffs else np.zeros(0, np.int64))
    vals = (np.concatenate([np.asarray(d.values, np.uint8) for d in diffs]) if diffs else np.zeros(0, np.uint8))
    meta = {"format": FORMAT, "shape": None if track.shape is None else list(track.shape),
            "resolution": track.resolution, "sensor": track.sensor,
            "replan_times": list(track.replan_times), "resolve_ms": list(track.resolve_ms)}
    arrays: dict[str, Any] = {
        "meta": np.array(json.dumps(meta)),
        "diff_t": np.array([d.t for d in diffs], dtype=np.float64),
        "diff_n": n.astype(np.int32),
        "diff_dindex": np.diff(idx, prepend=0).astype(np.int32),
        "diff_values": vals,
        "frame_t": np.array([f.t for f in frames], dtype=np.float64),
        "frame_stride": strides.astype(np.int32),
        "frame_n": counts.astype(np.int32),
        "frame_dcell": np.diff(cells, axis=0, prepend=np.zeros((1, 2), np.int64)).astype(np.int32),
        "frame_residual": residual.astype(np.int32),
        "frame_u": u.astype(np.int16),
    }
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def encode_track(track: SensedTrack, cap: int = MAX_HISTORY_BYTES) -> tuple[bytes | None, int]:
    """``(blob or None, field frames dropped to fit)``: the track's history as stored (module
    doc), at most ``cap`` bytes."""
    with track.lock:
        frames, diffs = list(track.frames), list(track.diffs)
    kept = len(frames)
    while True:
        blob = _pack(track, frames, diffs)
        if len(blob) <= cap:
            return blob, kept - len(frames)
        if len(frames) <= 1:
            return None, kept
        frames = (frames[:-1][::2] if len(frames) > 2 else []) + frames[-1:]


def _frames(z, h: float) -> list[FieldFrame]:
    counts = np.asarray(z["frame_n"], dtype=np.int64)
    strides = np.asarray(z["frame_stride"], dtype=np.int64)
    u = np.asarray(z["frame_u"], dtype=np.int64)
    cells = np.cumsum(np.asarray(z["frame_dcell"], dtype=np.int64), axis=0)
    length = _lengths(counts, strides, h)
    xy = _predict(cells, u, length, h) + np.asarray(z["frame_residual"], dtype=np.int64)
    ints = np.column_stack([xy, u]).astype(np.int32)
    ends = np.cumsum(counts)
    out = []
    for t, stride, a, b in zip(z["frame_t"], strides, ends - counts, ends, strict=True):
        unit = ints[a:b] / ARROW_SCALE
        # tails and heads for drawing: the arrows' own length (fieldviz.quiver)
        tails = unit[:, :2].astype(np.float32)
        heads = (unit[:, :2] + ARROW_LENGTH * int(stride) * h * unit[:, 2:]).astype(np.float32)
        out.append(FieldFrame(float(t), tails, heads, int(stride), unit_e4=ints[a:b].copy()))
    return out


def decode_track(blob: bytes, lidar=None, world=None) -> SensedTrack:
    """The track :func:`encode_track` stored, with the run's ``lidar`` (``LidarSpec``) and true
    ``world`` (``WorldGeometry``) for the rays and movers (None: the answer has no rays and no
    movers).  ValueError for a blob of another format."""
    with np.load(io.BytesIO(blob), allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        if meta.get("format") != FORMAT:
            raise ValueError(f"stored run history of format {meta.get('format')!r}, expected {FORMAT}")
        shape = None if meta["shape"] is None else (int(meta["shape"][0]), int(meta["shape"][1]))
        track = SensedTrack(shape, float(meta["resolution"]), lidar, world)
        track.sensor = bool(meta["sensor"])
        idx = np.cumsum(np.asarray(z["diff_dindex"], dtype=np.int64))
        vals = np.asarray(z["diff_values"], dtype=np.uint8)
        n = np.asarray(z["diff_n"], dtype=np.int64)
        ends = np.cumsum(n)
        track.diffs = [BeliefDiff(float(t), idx[a:b].astype(np.int32), vals[a:b].copy())
                       for t, a, b in zip(z["diff_t"], ends - n, ends, strict=True)]
        track.frames = _frames(z, track.resolution)
    track.replan_times = [float(v) for v in meta["replan_times"]]
    track.resolve_ms = [float(v) for v in meta["resolve_ms"]]
    return track
