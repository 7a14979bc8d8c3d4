"""Simulation: stepping (RK4, adaptive scipy, batch), events (reached / collided) and metrics."""

from __future__ import annotations

from .core import DEFAULT_DT_S, DEFAULT_DURATION_S, REST_SPEED_MPS, Context, Stepper, simulate, stepper
from .metrics import METRIC_NAMES
from .result import SimResult

__all__ = ["DEFAULT_DT_S", "DEFAULT_DURATION_S", "REST_SPEED_MPS", "METRIC_NAMES", "Context", "SimResult",
           "Stepper", "simulate", "stepper"]
