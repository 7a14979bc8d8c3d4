"""The live lab: FastAPI app (routes, sessions, caps) and, per session, a viser scene.

    from hpfviz.server import create_app, ServerSettings
    app = create_app(ServerSettings(port=8000))      # run with uvicorn; `hpfviz serve` does this

Only this package imports fastapi and viser.
"""

from __future__ import annotations

from .settings import ServerSettings


def create_app(*args, **kwargs):
    """See :func:`hpfviz.server.app.create_app` (imported lazily: fastapi is heavy)."""
    from .app import create_app as _create_app

    return _create_app(*args, **kwargs)


__all__ = ["ServerSettings", "create_app"]
