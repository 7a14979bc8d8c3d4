"""``GET /api/presets``, ``GET /api/controllers``, ``GET /api/health``."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request

from ...scenario import Scenario, load_scenario, preset_names, preset_summaries
from .. import engine
from ..schemas import ControllerInfo, PresetInfo
from . import manager_of

router = APIRouter(tags=["catalogue"])


@router.get("/presets", response_model=list[PresetInfo])
def presets():
    """The built-in scenarios (name and one-line description)."""
    return [{"name": k, "description": v} for k, v in preset_summaries().items()]


@router.get("/controllers", response_model=list[ControllerInfo])
def controllers():
    """Every controller with its robot, equation and parameters (defaults and ranges from its
    pydantic ``Params`` model, as JSON Schema and as readable ranges)."""
    return engine.controller_catalogue()


@router.get("/health")
def health(request: Request):
    """Load and caps: sessions, simulations in flight."""
    m = manager_of(request)
    s = m.settings
    return {
        "ok": True, "sessions": len(m.list()), "max_sessions": s.max_sessions,
        "simulations": m.sims_running, "max_sims_total": s.max_sims_total,
        "max_sims_per_session": s.max_sims_per_session, "max_upload_bytes": s.max_upload_bytes,
        "max_cells": s.max_cells, "max_run_duration_s": s.max_run_duration_s,
    }


@router.get("/presets/{name}", response_model=Scenario)
def preset(name: str):
    """One preset as a scenario (the page's preset picker PUTs it into the session)."""
    if name not in preset_names():
        raise HTTPException(404, f"unknown preset {name!r}; presets: {', '.join(preset_names())}")
    return load_scenario(name)
