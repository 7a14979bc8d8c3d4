"""Jointly sensitised damping for the differential drive (paper eq. 16, with the sign fix).

As eq. 15, and the reference speed is scaled by cos(e): full speed when aligned with the
guidance, zero at right angles, reverse when opposite::

    (T_R, T_L) = B^-1 [ Kp (|u_g| cos e, 0) - Kd (rho_dot, theta_dot - w_ref) ]  (eq. 16)

with e = wrap(theta - arg(u_g)) and w_ref = -k_theta e (NOTES section 4; with the paper's literal
sign (16) ends in reverse gear with a chattering heading).  rho_dot is the signed forward
speed v (see :mod:`.dd_linear`): (16) commands reverse, and damping |v| would run away.

:data:`PARAM_SETS` holds the two parameter sets of the cluttered-room test (Fig. 21-23, preset
``paper-clutter``): ``paper`` = Kp 0.001, Kd 60 on the raw field as printed, which follows the
holonomic path but crawls (about 1e-6 m/s in the reference room), and ``practical`` = a unit
field at a useful speed with a raised heading gain so the robot still keeps to the path.
"""

from __future__ import annotations

import numpy as np

from .base import register
from .dd_direction import DDDirectionParams
from .dd_linear import DDTorqueController

PARAM_SETS: dict[str, dict] = {
    "paper": {"scaling": "raw", "K": 2.0, "Kp": 0.001, "Kd": 60.0, "k_theta": 1.0},
    "practical": {"scaling": "unit", "a": 1.0, "Kp": 2.0, "Kd": 4.0, "k_theta": 4.0},
}
"""Named parameter sets for ``dd-joint`` (paper Fig. 21-23); see the module docstring."""


@register
class DDJoint(DDTorqueController):
    name = "dd-joint"
    equation = "eq. 16"
    Params = DDDirectionParams

    def accel(self, state, ug):
        g, e, v, w = self.parts(state, ug)
        return self.stack(self.p.Kp * g * np.cos(e) - self.p.Kd * v, -self.p.Kd * (w + self.p.k_theta * e))
