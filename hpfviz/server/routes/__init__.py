"""API routes, one module per resource: meta (presets, controllers), sessions (scenario,
obstacles, field, events), runs, files (map upload, exports)."""

from __future__ import annotations

from fastapi import Request

from ..sessions import ReadOnlySession, Session, SessionManager

#: Methods a view-only token may use: reading never changes a session.
READ_METHODS = ("GET", "HEAD")


def manager_of(request: Request) -> SessionManager:
    return request.app.state.manager


def session_of(request: Request, sid: str) -> Session:
    """The live session ``sid`` -- its owner id, or its view-only token for reading (404 for an
    unknown one, 403 :class:`ReadOnlySession` for a view-only token on a mutating request);
    marks it as used."""
    session, read_only = manager_of(request).resolve(sid)
    if read_only:
        if request.method not in READ_METHODS:
            raise ReadOnlySession()
        session.viewed = True
    return session


def is_view_token(request: Request, sid: str) -> bool:
    return manager_of(request).resolve(sid)[1]


def refuse_view_writes(request: Request) -> None:
    """Router dependency: 403 for a mutating request whose ``{sid}`` is a view-only token,
    before its body is parsed (so a viewer learns "read-only", not "your body is invalid")."""
    sid = request.path_params.get("sid")
    if sid is not None and request.method not in READ_METHODS:
        session_of(request, sid)
