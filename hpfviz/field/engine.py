"""The field engine: ``solve`` a layout into a :class:`Field` (paper eq. 1) and query it.

numpy/scipy/pyamg with numba kernels (no web, viser or schema imports); the scenario is
duck-typed in :func:`solve_field` (no pydantic here).
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from dataclasses import field as dc_field
from types import SimpleNamespace
from typing import Any, ParamSpec, Protocol, TypeVar

import numpy as np
import numpy.typing as npt

from ..errors import UserError
from ._jit import jit
from ._types import BoolArray, FloatArray, PointLike, Progress
from .analytic import RoadField, field_for
from .flatness import RemedyCache, relative_faces
from .gmg import GMG, HierarchyCache, Level, pcg
from .gmg_fine import warm_up_levels
from .grid import Grid
from .guidance import ROUNDOFF, FieldStats, LazyStats, TraceBatch, trace_batch, unitize
from .linear import solve_problem
from .nahpf import DirectionalRegion, solve_nahpf
from .problem import Problem, build_problem
from .sampling import (
    bilinear,
    build_faces,
    centre_values,
    centre_values_min,
    descent_min,
    face_flux,
    rest_point,
    rest_point_at_goal,
    sample_faces,
)
from .solvers import SolveInfo, one_blas_thread
from .trace import PollockTrace, pollock_many, pollock_trace


@dataclass(eq=False)
class Field:
    """A solved harmonic potential on a grid.

    ``potential (ny, nx)`` the true harmonic V (dimensionless, NaN off ``free``);
    ``faces (ny, nx, 6)`` the guidance as face values per cell (the RT0 field of the
    finite-volume fluxes, flatness-remedied: :mod:`hpfviz.field.sampling`), which
    :meth:`guidance`, the simulator and :meth:`trace` all sample; ``descent (ny, nx, 2)`` that
    guidance at the cell centres [1/m] (x, y components): for ordinary cells the central
    difference -grad V, on the start cells their launch vector, near the goal pointing at the
    goal point, off the domain the push-out vectors (a solve leaves it to be computed from
    ``faces`` when first read: :data:`PENDING`); ``blocked``/``free`` ``(ny, nx)`` bool;
    ``start``, ``goal`` (x, y) [m]; ``start_cells``/``goal_cells`` ``(ny, nx)`` bool terminal
    disks; ``equilibrium`` (x, y) [m] the one rest point of the guidance, the goal point.
    A :class:`~hpfviz.field.contracts.FaceFluxField`.
    """

    grid: Grid
    bc: str
    start: tuple[float, float]
    goal: tuple[float, float]
    blocked: BoolArray
    free: BoolArray
    potential: FloatArray
    descent: FloatArray
    faces: FloatArray
    info: SolveInfo
    stats: FieldStats
    start_cells: BoolArray
    goal_cells: BoolArray
    terminal_radius: float
    regions: tuple[DirectionalRegion, ...] = ()
    goal_point: bool = False
    problem: Problem | None = dc_field(default=None, repr=False)
    _cache: dict[str, Any] = dc_field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if self.descent is None:  # pending (PENDING): computed from the faces when first read
            del self.__dict__["descent"]

    def __getattr__(self, name: str) -> Any:  # only for attributes not set: a pending descent
        if name == "descent" and "faces" in self.__dict__:
            d = self.__dict__["descent"] = centre_values(self.__dict__["faces"])
            return d
        raise AttributeError(name)

    # ------------------------------------------------------------------ sampling
    def guidance(self, points: npt.ArrayLike, t: float | None = None, unit: bool = False) -> FloatArray:
        """-grad V [1/m] at world ``points (N, 2)`` [m] -> ``(N, 2)``, interpolated from the face
        fluxes (:func:`~hpfviz.field.sampling.sample_faces`): its normal component is
        continuous across faces and never points into a wall, and it vanishes at the goal
        point.  ``t`` is accepted and ignored (a time-varying analytic field shares this
        signature).  ``unit=True`` returns unit vectors (0 where |grad V| = 0).  Points in
        obstacles see the push-out field, points outside the world the border's values."""
        g = sample_faces(self.faces, self.grid.resolution, np.atleast_2d(np.asarray(points, dtype=float)))
        return unitize(g) if unit else g

    @property
    def equilibrium(self) -> tuple[float, float]:
        """The rest point of the guidance [m] (where the unit scaling tapers): the goal point,
        or within a quarter cell of it inside its cell when it lies near a cell face."""
        eq: tuple[float, float] | None = self._cache.get("equilibrium")
        if eq is None:
            if self._cache.get("goal_kink_faces") is self.faces:  # built here: a kink only at the goal point
                eq = rest_point_at_goal(self.faces, self.grid.resolution, self.goal)
            else:
                eq = rest_point(self.faces, self.grid.resolution, self.goal)
            self._cache["equilibrium"] = eq
        return eq

    def potential_at(self, points: npt.ArrayLike, t: float | None = None) -> FloatArray:
        """Potential V (N,) at world ``points (N, 2)`` [m], bilinear between the cell centres over
        the free corners (NaN where none is free); ``t`` is accepted and ignored."""
        return bilinear(self.potential, points, self.grid.resolution, skip_nan=True)

    def extra_metrics(self, result: Any) -> dict[str, Any]:
        """A grid field adds no metrics of its own to a run's (:mod:`hpfviz.sim.metrics`)."""
        return {}

    def value(self, points: npt.ArrayLike) -> FloatArray:
        """Potential V (N,) at world points: the value of the containing cell (NaN off ``free``)."""
        c = self.grid.cell_of(np.atleast_2d(points))
        v: FloatArray = self.potential[c[:, 0], c[:, 1]]
        return v

    def goal_radius(self) -> float:
        """Distance [m] from the goal at which a trace counts as arrived (within a cell)."""
        return self.terminal_radius + 1.0 * self.grid.resolution

    def default_max_length(self) -> float:
        """Default trace budget [m]: the length of a path through every free cell, plus slack."""
        return float(self.stats.free_cells) * self.grid.resolution + 4.0 * (self.grid.width + self.grid.height)

    def trace_many(
        self, starts: npt.ArrayLike, *, step: float | None = None, max_length: float | None = None,
        method: str = "pollock",
    ) -> TraceBatch:
        """Kinematic traces (eq. 2) from ``starts (N, 2)`` [m], compiled.  ``method`` 'pollock'
        (exact, cell by cell: :mod:`hpfviz.field.trace`; ``steps`` counts cells crossed) or
        'rk2' (normalised midpoint steps of ``step`` [m], default h/2, up to ``max_length``)."""
        h = self.grid.resolution
        st = np.atleast_2d(np.asarray(starts, dtype=float))
        if method == "pollock":
            budget = None if max_length is None else max(1, int(np.ceil(4.0 * max_length / h)))
            reached, crossed, end, entered, length, _, _ = pollock_many(self.faces, self.free, self.goal_cells, h, st,
                                                                    self.goal, max_cells=budget)
            return TraceBatch(reached=reached, steps=crossed, end=end, entered_obstacle=entered, length=length)
        if method != "rk2":
            raise UserError(f"trace method must be 'pollock' or 'rk2', not {method!r}")
        step = 0.5 * h if step is None else float(step)
        if max_length is None:
            max_length = self.default_max_length()
        return trace_batch(self.faces, self.blocked | ~self.free, h, st, self.goal, self.goal_radius(),
                           step=step, max_steps=int(np.ceil(max_length / step)))

    def trace_exact(self, start: PointLike | None = None, *, max_cells: int | None = None) -> PollockTrace:
        """The exact streamline from ``start`` (x, y) [m] (default the scenario start), with the
        cells it crosses, the face it leaves each by and the time spent in each
        (:class:`~hpfviz.field.trace.PollockTrace`)."""
        start = self.start if start is None else start
        return pollock_trace(self.faces, self.free, self.goal_cells, self.grid.resolution, start, self.goal,
                             max_cells=max_cells)

    def trace(
        self, start: PointLike | None = None, *, max_length: float | None = None, step: float | None = None,
        method: str = "pollock",
    ) -> FloatArray:
        """Kinematic path x' = -grad V (eq. 2) from ``start`` (x, y) [m] (default the
        scenario start) -> ``(M, 2)`` points [m].  ``method`` 'pollock' (default): the exact
        streamline, cell by cell in closed form, ending at the goal point
        (:meth:`trace_exact`); 'rk2': normalised midpoint steps of ``step`` (default h/2),
        stopping within a cell of the goal, when stuck, or after ``max_length`` [m]."""
        h = self.grid.resolution
        start = self.start if start is None else start
        if method == "pollock":
            return self.trace_exact(start).points
        if method != "rk2":
            raise UserError(f"trace method must be 'pollock' or 'rk2', not {method!r}")
        step = 0.5 * h if step is None else float(step)
        if max_length is None:
            max_length = self.default_max_length()
        _, path = trace_batch(
            self.faces, self.blocked | ~self.free, h, np.atleast_2d(start), self.goal, self.goal_radius(),
            step=step, max_steps=int(np.ceil(max_length / step)), keep_path=True,
        )
        return path

    def to_json(self) -> dict[str, Any]:
        """Summary for the CLI / API (plain JSON types)."""
        s, i = self.stats, self.info

        def f(x: float | None) -> float | None:
            return None if x is None or not np.isfinite(x) else float(x)

        return {
            "grid": [self.grid.nx, self.grid.ny],
            "resolution": self.grid.resolution,
            "bc": self.bc,
            "free_cells": int(s.free_cells),
            "unreachable_cells": int(s.unreachable_cells),
            "solver": i.method,
            "iterations": int(i.iterations),
            "residual": f(i.residual),
            "solve_s": float(i.solve_s),
            "setup_s": float(i.setup_s),
            "warm_started": bool(i.warm_started),
            "reused_factor": bool(i.reused_factor),
            "nahpf_iterations": int(i.nahpf_iterations),
            "flat_cells": int(s.flat_cells),
            "min_grad": f(s.min_grad),
            "median_grad": f(s.median_grad),
            "flatness_remedy": s.remedy,
            "remedy_levels": int(s.remedy_levels),
            "flat_cells_after_remedy": int(s.flat_cells_after),
            "min_descent": f(s.min_descent),
            "regions": len(self.regions),
        }


@jit
def _magnitudes(g: FloatArray, m: BoolArray, out: FloatArray) -> None:
    n = 0
    for j in range(m.shape[0]):
        for i in range(m.shape[1]):
            if m[j, i]:
                out[n] = np.sqrt(g[j, i, 0] * g[j, i, 0] + g[j, i, 1] * g[j, i, 1])
                n += 1


def magnitudes(g: FloatArray, m: BoolArray) -> FloatArray:
    """|g| over the cells of mask ``m`` (row-major), one compiled pass (``norm(g[m], axis=1)``
    copies the vectors first)."""
    out = np.empty(int(np.count_nonzero(m)))
    _magnitudes(np.ascontiguousarray(g), np.ascontiguousarray(m), out)
    return out


@jit
def _central_magnitudes(Fx: FloatArray, Fy: FloatArray, m: BoolArray, out: FloatArray) -> None:
    """|central difference -grad V| (the mean of each axis' two face fluxes) over the cells of
    ``m`` (row-major)."""
    n = 0
    for j in range(m.shape[0]):
        for i in range(m.shape[1]):
            if m[j, i]:
                gx = 0.5 * (Fx[j, i + 1] + Fx[j, i])
                gy = 0.5 * (Fy[j + 1, i] + Fy[j, i])
                out[n] = np.sqrt(gx * gx + gy * gy)
                n += 1


def _stats(mag: FloatArray, h: float, floor: float) -> tuple[float, float, int]:
    """(min, median, flat count) of the magnitudes ``mag`` (reordered in place)."""
    if not mag.size:
        return 0.0, 0.0, 0
    flat = int(np.count_nonzero(mag * h <= max(ROUNDOFF, floor)))
    return float(mag.min()), float(np.median(mag, overwrite_input=True)), flat


def raw_stats(
    V: FloatArray, g: FloatArray, domain: BoolArray, goal_cells: BoolArray, blocked: BoolArray, h: float,
    floor: float = 0.0,
) -> tuple[float, float, int]:
    """(min |grad V|, median |grad V|, flat cells) over domain \\ goal.  A cell is *flat* when
    |grad V| h is below round-off (:data:`ROUNDOFF`) or below ``floor`` (10x the solver's
    relative residual: differences smaller than the equation error are solver noise)."""
    m = domain & ~goal_cells
    return _stats(magnitudes(g, m), h, floor)


def flux_stats(
    Fx: FloatArray, Fy: FloatArray, domain: BoolArray, goal_cells: BoolArray, h: float, floor: float = 0.0,
) -> tuple[float, float, int]:
    """:func:`raw_stats` of the central difference -grad V of the face fluxes ``Fx``, ``Fy``
    (:func:`~hpfviz.field.sampling.face_flux`), in one compiled pass."""
    m = np.ascontiguousarray(domain & ~goal_cells)
    mag = np.empty(int(np.count_nonzero(m)))
    _central_magnitudes(np.ascontiguousarray(Fx), np.ascontiguousarray(Fy), m, mag)
    return _stats(mag, h, floor)


PENDING: Any = None
"""``Field(descent=PENDING)``: the descent is the faces' centre values, computed when first read."""
RAW_STATS = ("min_grad", "median_grad", "flat_cells")
"""The :class:`FieldStats` of the raw gradient (:func:`flux_stats`)."""
DESCENT_STATS = ("min_descent", "flat_cells_after")
"""The :class:`FieldStats` of the descent (:func:`~hpfviz.field.sampling.descent_min`)."""


def _raw_stats(V: FloatArray, prob: Problem, g_cells: BoolArray, h: float,
               floor: float) -> Callable[[], tuple[float, float, int]]:
    """The raw-gradient statistics of ``V`` (:func:`flux_stats` of its unremedied face fluxes),
    when first read (:class:`~hpfviz.field.guidance.LazyStats`)."""

    def raw() -> tuple[float, float, int]:
        Fx, Fy = face_flux(V, prob.domain, prob.cx, prob.cy, h, prob.wall_c, prob.wall_value)
        return flux_stats(Fx, Fy, prob.domain, g_cells, h, floor=floor)

    return raw


def guidance_faces(
    prob: Problem, Fx: FloatArray, Fy: FloatArray, s_cells: BoolArray, g_cells: BoolArray, goal: PointLike,
) -> tuple[FloatArray, FloatArray, float, int]:
    """A field's guidance from its face fluxes ``Fx``/``Fy`` (raw or remedied): ``(faces (ny, nx, 6),
    descent (ny, nx, 2), min |descent|, cells of zero descent)`` over the domain off the goal."""
    assert prob.grid is not None
    # the V = 1 source cells get a launch vector (a Dirichlet start is not held: no source)
    faces = build_faces(Fx, Fy, prob.domain, s_cells & prob.fixed, g_cells, goal, prob.grid.resolution)
    descent, min_descent, zero_descent = centre_values_min(faces, prob.domain, g_cells)
    return faces, descent, min_descent, zero_descent


def _solve(
    blocked: npt.ArrayLike,
    grid: Grid,
    start: PointLike,
    goal: PointLike,
    *,
    bc: str = "neumann",
    method: str = "gmg",
    tol: float = 1e-10,
    terminal_radius: float | None = None,
    regions: Iterable[DirectionalRegion] | None = (),
    warm: Field | None = None,
    progress: Progress | None = None,
    flatness: str = "relative",
    start_outflow: bool = True,
    goal_point: bool = False,
    hierarchy: HierarchyCache | None = None,
    remedy_cache: RemedyCache | None = None,
    domain: BoolArray | None = None,
) -> Field:
    """Solve the HPF of a layout.

    ``blocked (ny, nx)`` bool, ``grid`` its :class:`Grid`, ``start``/``goal`` (x, y) [m];
    ``bc`` 'neumann' (eq. 1) or 'dirichlet'; ``method`` 'gmg' (default: geometric multigrid,
    :mod:`hpfviz.field.gmg`) | 'amg' (pyamg) | 'direct' (LU with factor reuse) | 'sor';
    ``tol`` relative residual; ``terminal_radius`` [m] of the start/goal disks (default
    h/2: the containing cell); ``regions`` NAHPF directional regions (objects with x, y, w, h,
    direction_deg, strength); ``warm`` a previous Field (initial guess / factor reuse);
    ``progress(iteration, residual)`` optional callback; ``flatness`` 'relative' (nested
    relative re-solves, :mod:`hpfviz.field.flatness`) or 'none'; ``start_outflow`` (default on)
    makes the start set cover the start point's bilinear stencil
    (:func:`~hpfviz.field.problem.terminal_sets`; a start at a cell centre keeps its single
    cell; not applied with NAHPF regions).  The source cells carry one launch vector, the
    outflow direction (:func:`~hpfviz.field.sampling.build_faces`), so a robot at rest at the
    start moves toward the goal from its first step.  ``goal_point`` is accepted for
    compatibility: the face-flux guidance always comes to rest at the goal point.
    ``hierarchy`` (gmg, no regions) keeps the multigrid from one solve to the next
    (:class:`~hpfviz.field.gmg.HierarchyCache`: the re-planner's masks change a few cells at a time);
    ``remedy_cache`` keeps the flatness remedy's LU factors of small nested sub-problems from one
    solve to the next (:class:`~hpfviz.field.flatness.RemedyCache`); ``domain`` (no regions) the
    free cells 4-connected to the goal disk when the caller has flooded them already
    (:func:`~hpfviz.field.problem.build_problem`).
    """
    t0 = time.perf_counter()
    h = grid.resolution
    r = 0.5 * h if terminal_radius is None else float(terminal_radius)
    blocked = np.asarray(blocked, dtype=bool)
    region_set = tuple(regions or ())
    if region_set:
        prob, s_cells, g_cells, V, info = solve_nahpf(
            blocked, grid, start, goal, bc=bc, method=method, tol=tol, terminal_radius=r,
            regions=region_set, warm=warm, progress=progress,
        )
    else:
        prob, s_cells, g_cells = build_problem(blocked, grid, start, goal, bc=bc, terminal_radius=r,
                                               start_stencil=start_outflow, domain=domain)
        V, info = solve_problem(prob, method="direct_reuse" if method == "direct" else method, tol=tol, warm=warm,
                                progress=progress, hierarchy=hierarchy)
    if flatness not in ("relative", "none"):
        raise UserError(f"flatness must be 'relative' or 'none', not {flatness!r}")
    Fx, Fy = face_flux(V, prob.domain, prob.cx, prob.cy, h, prob.wall_c, prob.wall_value)
    levels = 0
    if flatness == "relative":  # a no-op when every cell is resolved
        Fx, Fy, levels = relative_faces(prob, V, Fx, Fy, method="auto", cache=remedy_cache)
    # the V = 1 source cells get a launch vector (a Dirichlet start is not held: no source)
    faces = build_faces(Fx, Fy, prob.domain, s_cells & prob.fixed, g_cells, goal, h)
    free_cells = int(np.count_nonzero(prob.domain))
    # a re-plan reads neither the raw-gradient statistics nor the descent: both wait until read
    stats = LazyStats(
        {RAW_STATS: _raw_stats(V, prob, g_cells, h, 10.0 * info.residual),
         DESCENT_STATS: functools.partial(descent_min, faces, prob.domain, g_cells)},
        free_cells=free_cells, unreachable_cells=int(np.count_nonzero(~blocked)) - free_cells,
        remedy=flatness if levels > 0 else "none", remedy_levels=levels,
    )
    info = replace(info, solve_s=time.perf_counter() - t0)
    return Field(
        grid=grid, bc=bc, start=(float(start[0]), float(start[1])), goal=(float(goal[0]), float(goal[1])),
        blocked=blocked, free=prob.domain.copy(), potential=V, descent=PENDING, faces=faces, info=info, stats=stats,
        start_cells=s_cells, goal_cells=g_cells, terminal_radius=r, regions=region_set, goal_point=bool(goal_point),
        problem=prob,
        _cache={"goal_kink_faces": faces} if info.terminal_solver is None else
        {"goal_kink_faces": faces, "terminal_solver": info.terminal_solver},
    )


P = ParamSpec("P")
R = TypeVar("R")


def _one_blas_thread(f: Callable[P, R]) -> Callable[P, R]:
    """``f`` with BLAS held to one thread for the call (BLAS runs only in small pieces in a solve:
    its threads cost more than they give)."""

    @functools.wraps(f)
    def pinned(*args: P.args, **kwargs: P.kwargs) -> R:
        with one_blas_thread():
            return f(*args, **kwargs)

    return pinned


solve = _one_blas_thread(_solve)


class ScenarioLike(Protocol):
    """What :func:`solve_field` reads of a scenario (:class:`hpfviz.scenario.Scenario`; ``field``, its
    ``bc`` and ``regions``, are read where present)."""

    @property
    def start(self) -> PointLike: ...
    @property
    def goal(self) -> PointLike: ...
    def occupancy(self) -> BoolArray: ...
    def check_layout(self, blocked: BoolArray | None = None) -> object: ...
    def grid(self) -> Grid: ...
    def terminal_radius(self) -> float: ...


def solve_field(scenario: ScenarioLike, *, checked: bool = False, blocked: BoolArray | None = None,
                **options: Any) -> Field:
    """Solve the field of a scenario (duck-typed: ``check_layout(blocked=)``, ``occupancy()``,
    ``grid()``, ``start``, ``goal``, ``field.bc``, ``field.regions``, ``terminal_radius()``).

    Options override the scenario's ``bc``, ``terminal_radius``, ``regions`` and pass on to
    :func:`solve` (``method``, ``tol``, ``warm``, ``progress``, ``flatness``, ``start_outflow``, ``goal_point``).
    ``checked=True`` skips :meth:`check_layout` for a caller that has just run it on this very
    scenario (the live lab validates every edit before solving it); ``blocked`` passes the
    occupancy that caller already rasterised."""
    if blocked is None:
        blocked = scenario.occupancy()  # rasterised once: the layout check and the solve share it
    if not checked:
        scenario.check_layout(blocked=blocked)
    spec = getattr(scenario, "field", None)
    options.setdefault("bc", getattr(spec, "bc", "neumann"))
    options.setdefault("terminal_radius", scenario.terminal_radius())
    options.setdefault("regions", tuple(getattr(spec, "regions", ()) or ()))
    return solve(blocked, scenario.grid(), scenario.start, scenario.goal, **options)


def field_for_scenario(scenario: ScenarioLike, *, solved: Field | None = None, **options: Any) -> Field | RoadField:
    """The field a scenario's runs use: its analytic field (the paper's road,
    :func:`hpfviz.field.analytic.field_for`) if it has one, else its grid field: ``solved`` (a
    field already solved for this scenario) when given, else :func:`solve_field` with ``options``."""
    f = field_for(scenario)
    if f is not None:
        return f
    return solved if solved is not None else solve_field(scenario, **options)


def _warm_up_layout() -> tuple[BoolArray, Grid, tuple[float, float], tuple[float, float]]:
    """A 160 x 160 room with a wall: its multigrid has every level kind (packed fine level,
    a packed intermediate level, a natural last level with its sparse LU)."""
    n = 160
    grid = Grid(nx=n, ny=n, resolution=0.1)
    blocked = np.zeros((n, n), dtype=bool)
    blocked[: int(0.7 * n), n // 2 : n // 2 + 3] = True
    return blocked, grid, (1.05, 1.05), (14.95, 14.95)


def _warm_up_nahpf_layout() -> tuple[
    BoolArray, Grid, tuple[float, float], tuple[float, float], tuple[DirectionalRegion, ...]
]:
    """A 72 x 72 room with a wall and one directional region: its Picard re-solves run the
    multigrid's natural (unpacked) fine level, which the solves of eq. 1 never use."""
    n = 72
    grid = Grid(nx=n, ny=n, resolution=0.1)
    blocked = np.zeros((n, n), dtype=bool)
    blocked[: int(0.6 * n), n // 2] = True
    region = SimpleNamespace(x=0.0, y=0.0, w=3.6, h=7.2, direction_deg=90.0, strength=4.0)
    return blocked, grid, (0.55, 0.55), (6.65, 6.65), (region,)


_WARM = {"done": False}
_WARM_LOCK = threading.Lock()


def warm_up() -> float:
    """Load every compiled kernel a solve uses (numba's on-disk cache costs ~0.6 s on the
    first solve of a process, ~0.04 s after); the live lab runs this in the background at
    start, so the first student's field shows its real solve time.  Once per process (later
    calls return at once); returns the seconds taken."""
    t0 = time.perf_counter()
    with _WARM_LOCK:
        if not _WARM["done"]:
            blocked, grid, start, goal = _warm_up_layout()
            solve(blocked, grid, start, goal)
            # the graph levels below the grid levels (masks whose coarse blocks leak, such as a
            # sensor's belief, reach them): the same room with its last grid level on graph levels
            prob, _, _ = build_problem(blocked, grid, start, goal)
            u, cx, cy, dg, rhs = prob.stencil()
            with one_blas_thread():
                pcg(GMG(Level(u, cx, cy, dg), max_lu=0), rhs, None, 1e-6)
            # a one-cell-wide dead end: the flatness remedy's escape flow of an exactly flat region
            dead_end = np.zeros((20, 20), dtype=bool)
            dead_end[10:, 4] = dead_end[10:, 6] = True
            solve(dead_end, Grid(nx=20, ny=20, resolution=0.1), (0.15, 0.15), (1.85, 0.15))
            blocked, grid, start, goal, regions = _warm_up_nahpf_layout()
            solve(blocked, grid, start, goal, regions=regions)
            warm_up_levels()  # deeper hierarchies than these solves'
            _WARM["done"] = True
    return time.perf_counter() - t0
