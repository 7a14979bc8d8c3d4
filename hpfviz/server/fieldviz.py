"""Field -> drawable geometry for the viser scene: the quiver sub-grid and NaN filling; cell-centred
grids are sampled by the field's one bilinear interpolation (:func:`hpfviz.field.sampling.bilinear`,
imported here for the scene).  Pure numpy (scipy for the NaN fill).

Grid convention of :mod:`hpfviz.field.grid`: arrays ``(ny, nx)`` indexed ``[iy, ix]``, cell
centres at ``((ix + 0.5) h, (iy + 0.5) h)`` [m].
"""

from __future__ import annotations

import numpy as np

from ..field.sampling import bilinear

ARROW_LENGTH = 0.8
"""A quiver arrow's length in strides of cells: ``ARROW_LENGTH * stride * h`` [m]."""

__all__ = ["bilinear", "fill_nan_nearest", "quiver"]


def quiver(descent: np.ndarray, free: np.ndarray, resolution: float, spacing: int, max_arrows: int):
    """Guidance arrows on a sub-grid of free cells.

    ``descent`` (ny, nx, 2) is -grad V per cell [1/m]; ``free`` (ny, nx) bool.  Arrows sit on
    every ``stride``-th cell centre (stride >= ``spacing``, raised until at most ``max_arrows``
    arrows remain), point along -grad V with a uniform length 0.8 * stride * h [m] (|grad V|
    varies over orders of magnitude, so only the direction is drawn).  Cells with zero or
    non-finite descent are skipped.  Returns ``(starts (N, 2), ends (N, 2), stride)`` [m]."""
    d = np.asarray(descent, dtype=float)
    ny, nx = d.shape[:2]
    mag = np.hypot(d[..., 0], d[..., 1])
    # |d| is finite exactly when both components are (hypot gives inf for an inf, NaN for a NaN)
    ok = np.asarray(free, dtype=bool) & np.isfinite(mag) & (mag > 0)
    stride = max(1, int(spacing))
    while True:
        off = stride // 2
        sub = ok[off::stride, off::stride]
        if sub.sum() <= max_arrows or stride >= max(nx, ny):
            break
        stride += 1
    jj, ii = np.nonzero(sub)
    jj, ii = jj * stride + off, ii * stride + off
    if len(jj) > max_arrows:  # only when even one arrow per world is too many (max_arrows tiny)
        jj, ii = jj[:max_arrows], ii[:max_arrows]
    h = resolution
    starts = np.stack([(ii + 0.5) * h, (jj + 0.5) * h], axis=1)
    u = d[jj, ii] / mag[jj, ii][:, None]
    length = ARROW_LENGTH * stride * h
    centre = starts
    return centre - 0.5 * length * u, centre + 0.5 * length * u, stride


def fill_nan_nearest(values: np.ndarray) -> np.ndarray:
    """Copy of ``values`` (ny, nx) with every NaN replaced by the nearest finite value (so that
    bilinear sampling next to a wall never mixes in NaN).  All-NaN input gives zeros."""
    v = np.array(values, dtype=float)
    bad = ~np.isfinite(v)
    if not bad.any():
        return v
    if bad.all():
        return np.zeros_like(v)
    from scipy import ndimage

    idx = ndimage.distance_transform_edt(bad, return_distances=False, return_indices=True)
    return v[tuple(idx)]
