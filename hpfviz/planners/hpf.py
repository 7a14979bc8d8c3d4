"""The HPF's own path: the pure gradient streamline x' = -grad V of the solved field (eq. 2
without dynamics), the path a kinematic robot would follow exactly."""

from __future__ import annotations

import numpy as np


def hpf_trace_path(field, start) -> np.ndarray:
    """The streamline (M, 2) [m] of ``field`` from ``start`` [m] to where it arrives or stops.
    The one place the arena traces the field: the exact cell-by-cell streamline (Pollock)."""
    return np.asarray(field.trace(tuple(float(v) for v in start), method="pollock"), dtype=float)
