"""Files: exports of a session (scenario JSON, field NPZ, metrics JSON/CSV, trajectory CSV,
GIF; the formats of :mod:`hpfviz.export`) and map uploads (ROS YAML + image, MovingAI .map,
PNG/PGM; the importers of :mod:`hpfviz.scenario.maps`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
from fastapi import APIRouter, Depends, File, Form, HTTPException, Query, Request, UploadFile
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from ... import export as export_
from ...errors import UserError
from ..schemas import EditResult
from . import refuse_view_writes, session_of
from .runs import _attachment, trajectory

router = APIRouter(tags=["files"], dependencies=[Depends(refuse_view_writes)])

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
    results = [r.result for r in runs if r.result is not None]
    if what == "scenario":
        return Response(export_.scenario_text(scenario), media_type="application/json",
                        headers=_attachment(f"{name}.json"))
    if what == "field":
        _, field = s.current_field(timeout=60.0)
        return Response(export_.field_bytes(field), media_type="application/octet-stream",
                        headers=_attachment(f"{name}-field.npz"))
    if what == "metrics":
        if not results and format == "json":
            return Response("[]\n", media_type="application/json", headers=_attachment(f"{name}-metrics.json"))
        if not results:
            raise HTTPException(404, "no finished runs yet: start a comparison first")
        return Response(export_.metrics_text(results, format), media_type="application/json" if format == "json"
                        else "text/csv", headers=_attachment(f"{name}-metrics.{format}"))
    if what == "trajectory":
        if not runs:
            raise HTTPException(404, "no runs yet: start a comparison first")
        return trajectory(request, sid, run or runs[-1].id, format="csv")
    if not results:
        raise HTTPException(404, "no finished runs to animate yet")
    data = export_.gif_bytes(scenario, results)
    return Response(data, media_type="image/gif", headers=_attachment(f"{name}.gif"))


# ---------------------------------------------------------------------------- map upload
#: Interactive grids from imported maps are kept at or below this many cells unless the
#: request names a resolution (the live lab re-solves on every edit).
MAP_TARGET_CELLS = 256 * 256


def _point(text: str | None, name: str):
    if text is None or text == "":
        return None
    try:
        x, y = (float(v) for v in text.replace("[", "").replace("]", "").split(","))
    except ValueError:
        raise UserError(f"{name}: expected 'x,y' in metres, got {text!r}") from None
    return (x, y)


def _auto_start_goal(occ) -> tuple[tuple[float, float], tuple[float, float]]:
    """Start near the lower-left of the largest free region, goal the farthest free cell of
    the same region from it (cell centres [m]); the user drags them afterwards."""
    from scipy import ndimage

    labels, n = ndimage.label(~occ.blocked)
    if n == 0:
        raise UserError(f"map {Path(occ.source).name}: every cell is blocked")
    sizes = ndimage.sum_labels(np.ones_like(labels), labels, index=np.arange(1, n + 1))
    iy, ix = np.nonzero(labels == 1 + int(np.argmax(sizes)))
    # keep away from walls: prefer cells whose distance to the nearest blocked cell is high
    dist = ndimage.distance_transform_edt(~occ.blocked)[iy, ix]
    ok = dist >= min(3.0, dist.max())
    iy, ix = iy[ok], ix[ok]
    h = occ.resolution
    pts = np.column_stack([(ix + 0.5) * h, (iy + 0.5) * h])
    s = pts[np.argmin(pts[:, 0] + pts[:, 1])]
    g = pts[np.argmax(np.hypot(*(pts - s).T))]
    return (float(s[0]), float(s[1])), (float(g[0]), float(g[1]))


@router.post("/sessions/{sid}/map", response_model=EditResult)
async def upload_map(
    request: Request, sid: str,
    files: Annotated[list[UploadFile], File(description="A ROS .yaml plus its image, a MovingAI .map, or a PNG/PGM.")],
    start: Annotated[str | None, Form(description="'x,y' [m]; default: picked in the largest free region.")] = None,
    goal: Annotated[str | None, Form(description="'x,y' [m]; default: the farthest free cell from the start.")] = None,
    resolution: Annotated[float | None, Form(gt=0, description="Grid cell [m]; default: the map's, coarsened to <= 65536 cells.")] = None,
    cell_size: Annotated[float | None, Form(gt=0, description="Cell size [m] of a MovingAI / image map (default 1 / 0.05).")] = None,
):
    """Import a map as the session's scenario (``map`` reference + world of the map's extent).
    A broken file gets 422 naming the file and the problem; the current layout is kept."""
    s = session_of(request, sid)
    from ...scenario import maps

    folder = s.upload_dir() / f"map{s.revision + 1}"
    folder.mkdir(parents=True, exist_ok=True)
    saved = []
    for up in files:
        name = Path(up.filename or "map").name or "map"
        data = await up.read()
        (folder / name).write_bytes(data)
        saved.append(folder / name)
    rank = {".yaml": 0, ".yml": 0, ".map": 1}
    main = min(saved, key=lambda p: rank.get(p.suffix.lower(), 2))
    if main.suffix.lower() not in maps.MAP_SUFFIXES:
        raise UserError(f"map: {main.name} is not a map file (accepted: {', '.join(maps.MAP_SUFFIXES)})")
    options = {}
    kind = {".yaml": "ros", ".yml": "ros", ".map": "movingai"}.get(main.suffix.lower(), "image")
    if kind in ("movingai", "image"):
        options["cell_size"] = cell_size or (1.0 if kind == "movingai" else 0.05)
    if kind == "ros":
        options["find_image_beside"] = True

    def build():
        occ = maps.load_map(main, **options)
        res = resolution
        if res is None:
            res = occ.resolution
            while (occ.width / res) * (occ.height / res) > MAP_TARGET_CELLS:
                res *= 2
        p_start, p_goal = _point(start, "start"), _point(goal, "goal")
        if p_start is None or p_goal is None:
            auto_s, auto_g = _auto_start_goal(occ)
            p_start, p_goal = p_start or auto_s, p_goal or auto_g
        sc = maps.scenario_from_map(main, p_start, p_goal, resolution=res, **options)
        return sc, s.apply(sc)

    scenario, rev = await run_in_threadpool(build)
    return {"revision": rev, "scenario": scenario}
