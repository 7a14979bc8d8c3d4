"""Simulation: stepping (RK4, adaptive scipy, batch), events (reached / collided) and metrics."""

from __future__ import annotations

from .core import DEFAULT_DT_S, DEFAULT_DURATION_S, REST_SPEED_MPS, Context, Stepper, simulate, stepper
from .batch import BatchResult, free_cell_starts, simulate_batch
from .metrics import METRIC_NAMES
from .result import SimResult

__all__ = ["BatchResult", "free_cell_starts", "simulate_batch", "DEFAULT_DT_S", "DEFAULT_DURATION_S", "REST_SPEED_MPS", "METRIC_NAMES", "Context", "SimResult",
           "Stepper", "simulate", "stepper"]
