"""Comparison runs: start, stop, pause/resume, reset, status + metrics, trajectories."""

from __future__ import annotations

import json
import re

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from .. import engine
from ..checks import check_run_timing
from ..errors import NotAllowed
from ..schemas import PauseRequest, RunInfo, RunRequest, RunsInfo
from . import refuse_view_writes, session_of

router = APIRouter(tags=["runs"], dependencies=[Depends(refuse_view_writes)])


def _runs(s) -> dict:
    with s.lock:
        runs = list(s.runs.values())
    return {"paused": s.paused, "runs": [r.info() for r in runs], "notes": list(s.run_notes)}


def check_assignment(request: Request, body: RunRequest) -> None:
    """With an assignment (``hpfviz serve --assignment``), every run must be one its checks need,
    with only the parameters ``may_change.parameters`` frees changed (409 naming the rule)."""
    assignment = getattr(request.app.state, "assignment", None)
    if assignment is None:
        return
    from ...assignments import run_not_allowed

    for i, c in enumerate(body.controllers):
        refused = run_not_allowed(assignment, c.controller, c.params)
        if refused is not None:
            raise NotAllowed(f"controllers[{i}]: {refused[1]}", refused[0])


@router.post("/sessions/{sid}/runs", response_model=RunsInfo, status_code=202)
async def start_runs(request: Request, sid: str, body: RunRequest):
    """Start a comparison: one run per controller on the session's current field (cancels the
    comparison in flight).  With an assignment, only the runs its checks need (409 otherwise).
    Runs stream to the viser scene and the event stream; poll ``GET .../runs`` or listen to
    ``.../events`` for status and metrics."""
    s = session_of(request, sid)
    check_run_timing(body, s.settings)  # reject a bad horizon/step before waiting for the field
    for c in body.controllers:  # and bad names/parameters
        engine.check_controller(c.controller, c.params)
    check_assignment(request, body)
    _, field = await s.await_field()
    records = await run_in_threadpool(s.start_runs, body, field)
    return {"paused": s.paused, "runs": [r.info() for r in records], "notes": list(s.run_notes)}


@router.get("/sessions/{sid}/runs", response_model=RunsInfo)
async def list_runs(request: Request, sid: str):
    """Every kept run (newest last) with status, progress and metrics."""
    return _runs(session_of(request, sid))


@router.post("/sessions/{sid}/runs/stop", response_model=RunsInfo)
def stop_runs(request: Request, sid: str):
    """Cancel the runs in flight (their status becomes ``cancelled``)."""
    s = session_of(request, sid)
    s.cancel_runs(join=True)
    return _runs(s)


@router.post("/sessions/{sid}/runs/pause", response_model=RunsInfo)
def pause_runs(request: Request, sid: str, body: PauseRequest):
    """Pause (``{"paused": true}``) or resume the runs in flight."""
    s = session_of(request, sid)
    s.set_paused(body.paused)
    return _runs(s)


@router.delete("/sessions/{sid}/runs", response_model=RunsInfo)
def reset_runs(request: Request, sid: str):
    """Reset: cancel the runs in flight and forget every run (the scene is cleared)."""
    s = session_of(request, sid)
    s.clear_runs()
    return _runs(s)


def _run(s, run_id: str):
    with s.lock:
        rec = s.runs.get(run_id)
    if rec is None:
        raise HTTPException(404, f"no run {run_id!r} in this session (kept: {', '.join(s.runs) or 'none'})")
    return rec


@router.get("/sessions/{sid}/runs/{run_id}", response_model=RunInfo)
async def get_run(request: Request, sid: str, run_id: str):
    return _run(session_of(request, sid), run_id).info()


@router.get("/sessions/{sid}/runs/{run_id}/trajectory")
def trajectory(request: Request, sid: str, run_id: str, format: str = Query("json", pattern="^(json|csv)$")):
    """The samples of one run: JSON ``{t, states, controls, state_names, control_names, frame, ...}``
    or CSV (one row per sample: ``t`` [s], the state columns, the control columns).  Positions,
    velocities, forces and headings are in the frame (``map.frame``) of the scenario the run ran
    on, even when the session's scenario has changed frame since; the JSON's ``frame``
    ``{x, y, yaw}`` is that frame (where the internal grid's origin lies in it, and its yaw)."""
    from ...export.framed import user_columns, user_events, user_runs

    s = session_of(request, sid)
    rec = _run(s, run_id)
    frame = rec.frame if rec.frame is not None else s.scenario.frame
    goal = rec.goal if rec.goal is not None else s.scenario.goal
    t, states, controls = rec.arrays()
    res = rec.result
    state_names = list(res.state_names) if res is not None else rec.state_names
    control_names = list(res.control_names) if res is not None else rec.control_names
    if format == "csv":
        from ...export import trajectory_text  # the project's one CSV layout

        if res is None:
            raise HTTPException(409, f"run {rec.id} is still {rec.status}: CSV is written when it finishes")
        text = trajectory_text(user_runs(res, frame), None if goal is None else frame.to_user(goal))
        return Response(text, media_type="text/csv", headers=_attachment(f"{rec.controller}-{rec.id}.csv"))
    body = engine.jsonable({
        **rec.info(), "state_names": state_names, "control_names": control_names,
        "t": t, "states": user_columns(states, state_names, frame),
        "controls": user_columns(controls, control_names, frame),
        "events": user_events(res.events, frame) if res is not None else [],
        "frame": frame.as_dict(),
    })
    # encoded here, as FastAPI would encode it, without its encoder's walk over every number (the
    # page polls the trajectories of a live comparison: that walk cost ~5x the encoding itself)
    return Response(json.dumps(body, ensure_ascii=False, allow_nan=False, separators=(",", ":")),
                    media_type="application/json")


@router.get("/sessions/{sid}/runs/{run_id}/belief")
def belief(request: Request, sid: str, run_id: str,
           t: float | None = Query(None, ge=0, le=1e9, allow_inf_nan=False,
                                   description="time [s]; default: the newest computed sample")):
    """A sensed or moving-world run at time ``t`` [s]: the belief (``shape`` [ny, nx], ``cells``
    run-length coded ``[state, count, ...]`` row by row from the bottom, states 0 unknown / 1
    free / 2 occupied, at most 2 nx ny integers), its ``counts`` and ``discovered_cells``, the
    re-plans up to t (``replan_times`` [s], ``resolve_ms``), the ``field`` the robot followed
    then (``arrows`` [[x, y, ux, uy]], at most 400), the ``rays`` of its scan at its pose
    (``origin``, ``endpoints``, ``hit``) and the ``movers``' offsets [m].  A run brought back
    from the database answers the same from its stored history.  409 for a run without a sensor
    or movers, and for a stored run without a history (recorded by an older hpfviz, or one whose
    history exceeded the store's cap)."""
    from ..sensedrun import belief_payload

    s = session_of(request, sid)
    rec = _run(s, run_id)
    track = rec.sensing
    if track is None:
        raise HTTPException(409, f"run {rec.id} keeps no belief: its scenario has no sensor or moving obstacles, "
                            "or the run was brought back from the database without its history")
    ts, states, _ = rec.arrays()
    names = list(rec.result.state_names) if rec.result is not None else list(rec.state_names)
    when = float(ts[-1]) if t is None and len(ts) else float(t or 0.0)
    traj = (np.asarray(ts, dtype=float), np.asarray(states, dtype=float), names) if len(ts) else None
    return engine.jsonable({"run": rec.id, **belief_payload(track, when, traj)})


def safe_stem(name: str, default: str, limit: int = 80) -> str:
    """``name`` as a file name stem safe in a ``Content-Disposition`` header and on any disk (the
    page's ``replayFileName`` applies the same rule): runs of characters other than ASCII letters,
    digits, ``.``, ``_`` and ``-`` become one ``_`` (quotes, slashes, non-Latin-1 text), leading
    dots and underscores go, at most ``limit`` characters stay; ``default`` when nothing is left."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).lstrip("._")[:limit] or default


def _attachment(name: str) -> dict:
    """The header that saves the answer as ``name`` (its stem made safe, its suffix kept)."""
    stem, dot, suffix = name.rpartition(".")
    if not dot:
        stem, suffix = name, ""
    safe = safe_stem(stem, "download", 120) + ("." + safe_stem(suffix, "", 16) if suffix else "")
    return {"Content-Disposition": f'attachment; filename="{safe}"'}
