"""Every size cap in one place (documented in README "Limits").

They can be raised through environment variables with the ``HPFVIZ_`` prefix, e.g.
``HPFVIZ_MAX_CELLS=16000000``.  Core numerics read them; nothing here imports the web layer.
"""

from __future__ import annotations

import os


def _env_int(name: str, default: int) -> int:
    try:
        return int(os.environ.get(f"HPFVIZ_{name}", default))
    except ValueError:
        return default


def _env_float(name: str, default: float) -> float:
    try:
        return float(os.environ.get(f"HPFVIZ_{name}", default))
    except ValueError:
        return default


MAX_CELLS = _env_int("MAX_CELLS", 4_000_000)
"""Largest grid (nx * ny) a scenario may ask for."""

MAX_OBSTACLES = _env_int("MAX_OBSTACLES", 2_000)
"""Largest number of obstacles (rect, circle, polygon) in one scenario."""

MAX_POLYGON_POINTS = _env_int("MAX_POLYGON_POINTS", 1_000)
"""Largest number of vertices of one polygon obstacle."""

MAX_WORLD_SIZE_M = _env_float("MAX_WORLD_SIZE_M", 10_000.0)
"""Largest world width or height [m]."""

MAX_DURATION_S = _env_float("MAX_DURATION_S", 3_600.0)
"""Longest simulated horizon [s]."""

MAX_STEPS = _env_int("MAX_STEPS", 2_000_000)
"""Largest number of integration steps of one run (duration / dt)."""
