"""Path metrics shared by every method, so a grid path, an OMPL path, a streamline and a
simulated trajectory are measured alike.

* ``path_length`` [m]: the polyline's length.
* ``min_clearance_m`` / ``mean_clearance_m``: the exact clearance (distance to the nearest
  obstacle or wall, :meth:`Workspace.clearance`) at the path's vertices and every ``ds / 8``
  metres along it (mean weighted by arc length).  Whether a path collides is decided by the
  exact segment check (:meth:`Workspace.path_valid`), not by these samples.
* ``turning_deg``: total absolute heading change, the sum of |angle| between consecutive
  chords of the resampled path [deg] (a straight path has 0; a grid path's 45 degree corners count).
* ``max_curvature`` [1/m]: the largest chord-to-chord angle divided by ``ds``.  A polyline's
  corner has infinite curvature in the limit, so this is the curvature at resolution ``ds``;
  every method is measured at the same ``ds`` (a quarter grid cell by default).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def polyline_length(path: np.ndarray) -> float:
    p = np.asarray(path, dtype=float)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def resample(path: np.ndarray, ds: float) -> np.ndarray:
    """Points every ``ds`` metres of arc length along a polyline (both ends kept)."""
    p = np.asarray(path, dtype=float)
    seg = np.hypot(*np.diff(p, axis=0).T)
    keep = np.concatenate([[True], seg > 0])
    p, seg = p[keep], seg[seg > 0]
    if len(p) < 2:
        return p
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(np.ceil(s[-1] / ds)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])


@dataclass(frozen=True)
class PathMetrics:
    path_length: float
    min_clearance_m: float
    mean_clearance_m: float
    turning_deg: float
    max_curvature: float


def path_metrics(ws, path: np.ndarray, ds: float | None = None) -> PathMetrics:
    """The metrics of a polyline (M, 2) [m] in workspace ``ws``; ``ds`` default ``ws.cell / 4``."""
    ds = ws.cell / 4 if ds is None else float(ds)
    q = resample(path, ds)
    fine = resample(path, ds / 8)  # clearance sampled 8x finer: a corner clipped between samples shows
    c = ws.clearance(fine)
    if len(fine) > 1:
        w = np.zeros(len(fine))
        gap = np.hypot(*np.diff(fine, axis=0).T)
        w[:-1] += gap / 2
        w[1:] += gap / 2
        mean_c = float((c * w).sum() / w.sum())
    else:
        mean_c = float(c[0])
    min_c = float(min(c.min(), ws.clearance(path).min()))
    step = np.hypot(*np.diff(q, axis=0).T)
    if len(q) > 2:
        h = np.arctan2(*np.diff(q, axis=0).T[::-1])
        turn = np.abs((np.diff(h) + np.pi) % (2 * np.pi) - np.pi)
        turning, kmax = float(np.degrees(turn.sum())), float(turn.max() / step.mean())
    else:
        turning, kmax = 0.0, 0.0
    return PathMetrics(polyline_length(path), min_c, mean_c, turning, kmax)
