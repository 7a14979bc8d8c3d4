"""API routes, one module per resource: meta (presets, controllers), sessions (scenario,
obstacles, field, events), runs, files (map upload, exports)."""

from __future__ import annotations

from fastapi import Request

from ..sessions import Session, SessionManager


def manager_of(request: Request) -> SessionManager:
    return request.app.state.manager


def session_of(request: Request, sid: str) -> Session:
    """The live session ``sid`` (404 otherwise); marks it as used."""
    return manager_of(request).get(sid)
