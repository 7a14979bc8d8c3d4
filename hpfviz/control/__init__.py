"""Controllers, one per file, registered by public name (see :mod:`hpfviz.control.base`)."""

from __future__ import annotations

import importlib

from .base import (
    REGISTRY,
    TAPER_RADIUS_M,
    Controller,
    ControllerParams,
    controller_names,
    get_controller,
    make_controller,
    param_range,
    param_specs,
    register,
    scaled_guidance,
)

# Built-in controllers; a module not written yet (or owned by another engineer and still
# missing) is skipped so the package stays importable.
_BUILTIN = ["kinematic", "linear_damping", "nadf", "sliding_mode", "apf",
            "dd_kinematic", "dd_linear", "dd_direction", "dd_joint", "dd_torque",
            "dd_undamped"]  # dd_undamped: Fig. 15 contrast (engineer B)
for _mod in _BUILTIN:
    try:
        importlib.import_module(f"{__name__}.{_mod}")
    except ModuleNotFoundError as _exc:
        if _exc.name != f"{__name__}.{_mod}":
            raise

__all__ = [
    "REGISTRY", "TAPER_RADIUS_M", "Controller", "ControllerParams", "controller_names", "get_controller",
    "make_controller", "param_range", "param_specs", "register", "scaled_guidance",
]
