"""Files: exports of a session (scenario JSON, field NPZ, metrics JSON/CSV, trajectory CSV,
GIF) and map uploads (ROS YAML + image, MovingAI .map, PNG) once the importers exist."""

from __future__ import annotations

import io
import json

import numpy as np
from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import Response

from .. import engine
from . import session_of
from .runs import _attachment, trajectory

router = APIRouter(tags=["files"])

EXPORTS = ("scenario", "field", "metrics", "trajectory", "gif")


@router.get("/sessions/{sid}/export/{what}")
def export(
    request: Request, sid: str, what: str,
    format: str = Query("json", pattern="^(json|csv)$", description="metrics: json or csv"),
    run: str | None = Query(None, description="trajectory: the run id (default: the newest run)"),
):
    """Download ``scenario`` (JSON, loadable by ``hpfviz --scenario``), ``field`` (NPZ:
    potential (ny, nx), descent (ny, nx, 2) [1/m], free, blocked, grid), ``metrics`` (one row
    per run), ``trajectory`` (CSV of one run) or ``gif`` (animation of the comparison)."""
    s = session_of(request, sid)
    if what not in EXPORTS:
        raise HTTPException(404, f"unknown export {what!r}; accepted: {', '.join(EXPORTS)}")
    with s.lock:
        scenario = s.scenario
        runs = list(s.runs.values())
    name = scenario.name or "scenario"
    if what == "scenario":
        return Response(scenario.model_dump_json(indent=2), media_type="application/json",
                        headers=_attachment(f"{name}.json"))
    if what == "field":
        _, field = s.current_field()
        buf = io.BytesIO()
        g = field.grid
        np.savez_compressed(
            buf, potential=field.potential, descent=field.descent, free=field.free, blocked=field.blocked,
            grid=np.array([g.nx, g.ny, g.resolution]), start=np.asarray(scenario.start), goal=np.asarray(scenario.goal),
        )
        return Response(buf.getvalue(), media_type="application/octet-stream", headers=_attachment(f"{name}-field.npz"))
    if what == "metrics":
        rows = [{"run": r.id, "controller": r.controller, "status": r.status, **engine.jsonable(r.metrics)} for r in runs]
        if format == "json":
            return Response(json.dumps(rows, indent=2), media_type="application/json",
                            headers=_attachment(f"{name}-metrics.json"))
        keys: list[str] = []
        for row in rows:
            keys += [k for k in row if k not in keys]
        lines = [",".join(keys)] + [",".join("" if row.get(k) is None else str(row.get(k)) for k in keys) for row in rows]
        return Response("\n".join(lines) + "\n", media_type="text/csv", headers=_attachment(f"{name}-metrics.csv"))
    if what == "trajectory":
        if not runs:
            raise HTTPException(404, "no runs yet: start a comparison first")
        return trajectory(request, sid, run or runs[-1].id, format="csv")
    # gif
    finished = [r for r in runs if r.result is not None]
    if not finished:
        raise HTTPException(404, "no finished runs to animate yet")
    try:
        from ...export import comparison_gif
    except ImportError:
        raise HTTPException(501, "GIF export is not available in this build") from None
    _, field = s.current_field()
    data = comparison_gif(scenario, field, [r.result for r in finished])
    return Response(data, media_type="image/gif", headers=_attachment(f"{name}.gif"))
