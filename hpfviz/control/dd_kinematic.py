"""Kinematic HPF planner for the differential drive (paper eq. 7 and 10, with the sign fix).

Eq. 7 sets the forward speed to the guidance magnitude and the turning rate from the heading
error; eq. 10 maps them to wheel speeds with A^+ = A^-1 (eq. 9)::

    v = |u_g|,   w = -k_theta wrap(theta - arg(u_g))                          (eq. 7, NOTES 4)
    (omega_R, omega_L) = A^-1 (v, w)                                          (eq. 10)

The paper prints w = theta - arg(-grad V); that sign is unstable (the heading runs away from
the guidance), so, as NOTES section 4 binds, the turning command is -k_theta e.  With the raw
scaling read K in m²/s so that v [m/s] (as for the holonomic ``kinematic`` controller).

Known limit (measured on ``paper-clutter``): v = |u_g| ignores the heading, so near a goal the
robot circles inside the 2 % band instead of stopping (a unicycle cannot stop on a point with
this law); eq. 16's cos(e) factor is what fixes it.  On the road (no goal) it converges to the
centre line from any initial heading.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from ..robots.diff_drive import DiffDriveParams, heading_error
from .base import Controller, ControllerParams, register


class DDKinematicParams(ControllerParams):
    k_theta: float = Field(1.0, gt=0, le=1e3, description="Heading gain k_theta [1/s]: w = -k_theta e.")


@register
class DDKinematic(Controller):
    name = "dd-kinematic"
    robot = "diff-drive"
    model = "dd-kinematic"
    equation = "eq. 7, 10"
    Params = DDKinematicParams

    def __init__(self, params=None):
        super().__init__(params)
        self.robot_params = DiffDriveParams()

    def bind(self, context) -> None:
        """Take r and W from the scenario's robot block (A of eq. 9 depends on them)."""
        sc = context.get("scenario") if context else None
        if sc is not None and getattr(sc, "robot", None) is not None:
            self.robot_params = DiffDriveParams.from_robot(sc.robot)

    def command(self, state: np.ndarray, ug: np.ndarray) -> np.ndarray:
        """(v [m/s], w [rad/s]) (N, 2) of eq. 7 with the sign fix."""
        e = heading_error(state[:, 2], ug)
        return np.column_stack([np.hypot(ug[:, 0], ug[:, 1]), -self.p.k_theta * e])

    def __call__(self, t: float, state: np.ndarray, ug: np.ndarray) -> np.ndarray:
        """Wheel speeds (omega_R, omega_L) (N, 2) [rad/s] = A^-1 (v, w) (eq. 10)."""
        return self.command(state, ug) @ self.robot_params.A_inv().T
