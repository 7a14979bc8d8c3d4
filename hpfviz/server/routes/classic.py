"""The "classic planners" overlay: A*, Theta* and RRT-Connect paths of the current layout."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Request
from starlette.concurrency import run_in_threadpool

from ..schemas import ClassicInfo, ClassicRequest
from . import refuse_view_writes, session_of

router = APIRouter(tags=["classic planners"], dependencies=[Depends(refuse_view_writes)])


@router.get("/sessions/{sid}/classic", response_model=ClassicInfo)
def get_classic(request: Request, sid: str):
    """The paths and metrics on screen (``enabled`` false: the overlay is off).  Updates arrive
    on the event stream as ``classic`` events: the overlay re-plans after every edit, in the
    background, and a plan overtaken by a newer layout is dropped."""
    s = session_of(request, sid)
    with s.lock:
        return dict(s.classic)


@router.put("/sessions/{sid}/classic", response_model=ClassicInfo)
async def set_classic(request: Request, sid: str, body: ClassicRequest):
    """Switch the overlay on or off (the same as the 3D scene's checkbox); the paths follow as
    a ``classic`` event once planned."""
    s = session_of(request, sid)
    return await run_in_threadpool(s.set_classic, body.enabled)
