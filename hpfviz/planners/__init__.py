"""Classic planners beside the HPF: grid search, OMPL's sampling planners and the field's own
streamline, all measured by one validity check (:mod:`.workspace`) and one set of metrics
(:mod:`.metrics`).  Pure numerics: no server, viser or command-line imports.

Planners (:data:`PLANNERS`):

* ``dijkstra``, ``astar``, ``theta*`` - grid search on the workspace's occupancy grid, MovingAI
  rules (:mod:`.grid`);
* ``rrt-connect``, ``rrt*``, ``prm`` - OMPL, seeded, with a time budget (:mod:`.sampling`);
* ``hpf-trace`` - the pure gradient streamline of the solved harmonic field (:mod:`.hpf`).

:func:`plan` runs one of them for one start/goal and returns a :class:`PlanResult`;
:mod:`.arena` runs whole studies (every query x every planner and every hpfviz controller).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import UserError
from .grid import GRID_PLANNERS
from .hpf import hpf_trace_path
from .metrics import PathMetrics, path_metrics
from .sampling import OMPL_PLANNERS
from .workspace import Workspace, workspace_for

PLANNERS = (*GRID_PLANNERS, *OMPL_PLANNERS, "hpf-trace")
DEFAULT_TIME_BUDGET_S = 1.0


@dataclass(frozen=True)
class PlanResult:
    """One planner on one query.  ``path`` (M, 2) [m] or None; lengths and clearances [m];
    ``turning_deg`` [deg]; ``max_curvature`` [1/m]; ``plan_time_s`` wall time of the planning
    (for ``hpf-trace`` the field solve plus the trace); ``status`` says what happened."""

    method: str
    success: bool
    status: str
    path_length: float | None
    min_clearance_m: float | None
    mean_clearance_m: float | None
    turning_deg: float | None
    max_curvature: float | None
    plan_time_s: float
    path: np.ndarray | None = field(default=None, repr=False, compare=False)


def check_planners(names) -> list[str]:
    """The names as a list; :class:`UserError` naming the valid ones for any unknown name."""
    names = list(dict.fromkeys(n.strip() for n in names if n.strip()))
    bad = [n for n in names if n not in PLANNERS]
    if bad:
        raise UserError(f"unknown planner(s) {', '.join(bad)}; valid: {', '.join(PLANNERS)}")
    return names


def _result(ws, method, path, status, t, extra_ok=True) -> PlanResult:
    if path is None:
        return PlanResult(method, False, status, None, None, None, None, None, t)
    m: PathMetrics = path_metrics(ws, path)
    return PlanResult(method, bool(extra_ok), status, m.path_length, m.min_clearance_m, m.mean_clearance_m,
                      m.turning_deg, m.max_curvature, t, path)


def plan(ws: Workspace, start, goal, method: str, *, time_budget: float = DEFAULT_TIME_BUDGET_S, seed: int = 0,
         field=None, graph=None, field_time_s: float = 0.0) -> PlanResult:
    """Run planner ``method`` from ``start`` to ``goal`` [m] in workspace ``ws``.

    Grid planners start and end at the cells holding the points (whose centres they are for
    MovingAI queries; other points are joined to their cell centre by a straight piece).
    ``field`` (a solved :class:`hpfviz.field.Field` for this goal) is needed by ``hpf-trace``,
    whose ``plan_time_s`` adds ``field_time_s`` (the solve).  ``graph`` reuses the Dijkstra graph.
    A start or goal that is not a valid state is the status ``invalid start`` / ``invalid goal``."""
    check_planners([method])
    if not time_budget > 0:
        raise UserError(f"time budget must be > 0 s, got {time_budget}")
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    for label, p in (("start", start), ("goal", goal)):
        if not ws.point_valid(*p):
            return PlanResult(method, False, f"invalid {label}", None, None, None, None, None, 0.0)
    t0 = time.perf_counter()
    if method in GRID_PLANNERS:
        sc, gc = ws.cell_of(start), ws.cell_of(goal)
        if ws.blocked[sc] or ws.blocked[gc]:
            return PlanResult(method, False, "blocked cell", None, None, None, None, None, 0.0)
        fn = GRID_PLANNERS[method]
        cells, _ = fn(ws, sc, gc, graph) if method == "dijkstra" else fn(ws, sc, gc)
        t = time.perf_counter() - t0
        if cells is None:
            return _result(ws, method, None, "no path", t)
        path = ws.centres(cells)
        if np.hypot(*(path[0] - start)) > 0:
            path = np.vstack([start, path])
        if np.hypot(*(path[-1] - goal)) > 0:
            path = np.vstack([path, goal])
        valid = ws.path_valid(path)  # grid cells are inflated by the radius; the exact check has the last word
        return _result(ws, method, path, "solved" if valid else "invalid path", t, extra_ok=valid)
    if method in OMPL_PLANNERS:
        from .sampling import ompl_plan

        path, status, t = ompl_plan(ws, start, goal, method, time_budget, seed)
        return _result(ws, method, path, status, t)
    if field is None:
        raise UserError("hpf-trace needs the solved field of the query")
    path = hpf_trace_path(field, start)
    t = time.perf_counter() - t0 + field_time_s
    reached = np.hypot(*(path[-1] - goal)) <= field.goal_radius()
    if reached and np.hypot(*(path[-1] - goal)) > 0 and ws.segment_valid(path[-1], goal):
        path = np.vstack([path, goal])  # the trace stops within a cell of the goal: close it, as the planners do
    valid = ws.path_valid(path)
    status = "collided" if not valid else ("reached" if reached else "stuck")
    return _result(ws, method, path, status, t, extra_ok=reached and valid)


__all__ = ["PLANNERS", "DEFAULT_TIME_BUDGET_S", "PlanResult", "Workspace", "check_planners", "hpf_trace_path",
           "path_metrics", "plan", "workspace_for"]
