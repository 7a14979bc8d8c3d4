"""Re-solving a field on a changed obstacle mask as a robot learns its world or its world moves.

A run that learns its world (a sensor's belief) or whose world moves hands every new mask to a
:class:`Replanner`.  It

* skips the solve when the mask the solve sees is unchanged (:meth:`Replanner.changed`);
* clears the goal's terminal cells and the robot's own cell from the mask (:func:`plan_mask`),
  so the goal cell stays the sink and the robot stays in the domain even when a margin reaches it;
* refuses (returns None) when the robot's cells are cut off from the goal's
  (:func:`goal_reachable`): the caller ends the run as ``unreachable`` or waits;
* solves with V = 1 at the source and V = 0 at the goal, warm-started from the previous field:
  its potential is the initial guess of the multigrid-preconditioned CG.  The source is at the
  robot (``source="robot"``, the default: the field of "from here to the goal"), or it stays at
  the run's start (``source="start"``): then a changed mask perturbs the previous solution only
  near the changed cells and CG starts closer to the new one (about two CG iterations fewer per
  re-solve, docs/sensing.md); a source cut off from the goal moves to where the robot is.  The
  robot's own cell is cleared either way, so the robot is always in the domain, and a harmonic
  field has no local minimum there: it descends to the goal from every cell of the domain.

What is reused: the previous potential (as ``x0``), the solve options, and the multigrid's solve
below its grid levels (a sparse LU or Cholesky factor, or the graph levels), kept in a
:class:`~hpfviz.field.gmg.HierarchyCache` while the mask changes a few cells at a time.  The fine
level and the grid levels are rebuilt for each mask, so every re-solve is a solve of the new mask
to the usual tolerance (docs/solvers.md).  The flatness remedy keeps its own
:class:`~hpfviz.field.flatness.RemedyCache`: the LU factors of small nested sub-problems by
geometry (a repeated one is solved with the very factor a fresh LU computes, so the remedied
field does not depend on what the cache holds).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import UserError
from .deferred import Deferred, defer
from .engine import Field, solve
from .flatness import RemedyCache
from .gmg import HierarchyCache
from .grid import Grid, disk_cells
from .problem import reachable, stencil_cells

BoolGrid = npt.NDArray[np.bool_]


def terminal_cells(grid: Grid, point: tuple[float, float], radius: float) -> BoolGrid:
    """The cells a terminal at ``point`` [m] holds: its disk of ``radius`` [m] and its bilinear stencil."""
    out: BoolGrid = disk_cells(grid, point, radius) | stencil_cells(grid, point)
    return out


def _cleared(blocked: BoolGrid, goal_cells: BoolGrid, grid: Grid, start: tuple[float, float]) -> BoolGrid:
    """:func:`plan_mask` with the goal's terminal cells ``goal_cells`` given."""
    out: BoolGrid = np.asarray(blocked, dtype=bool) & ~goal_cells
    i, j = int(start[0] // grid.resolution), int(start[1] // grid.resolution)
    if 0 <= j < out.shape[0] and 0 <= i < out.shape[1]:
        out[j, i] = False
    return out


def plan_mask(blocked: BoolGrid, grid: Grid, start: tuple[float, float], goal: tuple[float, float],
              radius: float) -> BoolGrid:
    """What the solve sees: ``blocked`` with the goal's terminal cells cleared (the goal stays the
    sink even when a margin reaches it) and the one cell the start lies in (the robot's own cell
    stays a source); the start's other cells keep their state, so a source never reaches into an
    obstacle the robot is beside."""
    return _cleared(blocked, terminal_cells(grid, goal, radius), grid, start)


def _domain(free: BoolGrid, goal_cells: BoolGrid, goal_disk: BoolGrid, start_cells: BoolGrid) -> BoolGrid | None:
    """:func:`goal_domain` with the goal's terminal cells, its disk and the start's terminal cells given."""
    seeds = goal_cells & free
    if not seeds.any():
        return None
    domain = reachable(free, goal_disk & free)
    # the goal disk lies in the goal's terminal cells, so the flood from the disk is the flood from
    # all of them when it reaches every free one of them; else the components differ
    region = domain if bool(domain[seeds].all()) else reachable(free, seeds)
    return domain if bool((region & start_cells).any()) else None


def goal_domain(mask: BoolGrid, grid: Grid, start: tuple[float, float], goal: tuple[float, float],
                radius: float) -> BoolGrid | None:
    """The domain of the solve on ``mask`` (the free cells 4-connected to the goal disk of
    ``radius``: :func:`~hpfviz.field.problem.build_problem`'s) when :func:`goal_reachable`, else None."""
    return _domain(~np.asarray(mask, dtype=bool), terminal_cells(grid, goal, radius), disk_cells(grid, goal, radius),
                   terminal_cells(grid, start, radius))


def goal_reachable(mask: BoolGrid, grid: Grid, start: tuple[float, float], goal: tuple[float, float],
                   radius: float) -> bool:
    """True when a 4-connected path of free cells of ``mask`` joins the start's terminal cells to the goal's."""
    return goal_domain(mask, grid, start, goal, radius) is not None


@dataclass(frozen=True)
class Replan:
    """One re-solve: the new ``field`` (None when the goal is cut off) and its wall time [ms];
    ``deferred`` the pending flatness remedy of ``field`` (:class:`~hpfviz.field.deferred.Deferred`)
    when ``defer_remedy`` left one: ``field`` is then the field before it, else the final field."""

    field: Field | None
    ms: float
    deferred: Deferred | None = None


SOURCES = ("robot", "start")
"""Where a re-plan puts the source (V = 1): ``robot`` at the robot, at every re-plan; ``start``
where the first field had it (the run's start) while it stays joined to the goal; a change that
cuts it off moves it to the robot's position of that re-plan, where it is kept in turn."""


class Replanner:
    """Re-solves ``field`` (the run's current one) as the mask changes; see the module doc.

    ``options`` are passed to :func:`hpfviz.field.solve` (``bc``, ``regions``, ``tol``, ...);
    the terminal radius and the goal are the first field's; ``mask`` the mask ``field`` was
    solved for, before its terminal cells were cleared (default ``field.blocked``); ``source``
    where the re-plans put the source (:data:`SOURCES`)."""

    def __init__(self, field: Field, mask: BoolGrid | None = None, source: str = "robot", **options: Any):
        if source not in SOURCES:
            raise UserError(f"source must be one of {', '.join(SOURCES)}, not {source!r}")
        self.source = source
        self._source = (float(field.start[0]), float(field.start[1]))
        self._field = field
        self._deferred: Deferred | None = None
        self.options = options
        self.radius = float(field.terminal_radius)
        self.goal = (float(field.goal[0]), float(field.goal[1]))
        self._mask: BoolGrid = np.asarray(field.blocked if mask is None else mask, dtype=bool).copy()
        self.hierarchy = HierarchyCache()
        self.remedy = RemedyCache()
        self._goal_key: tuple[tuple[float, float], float] | None = None
        self._goal_cells = self._goal_disk = np.zeros((0, 0), dtype=bool)

    @property
    def field(self) -> Field:
        """The current field, its flatness remedy applied (a deferred one runs now)."""
        if self._deferred is not None:
            self._field = self._deferred.apply()
            self._deferred = None
        return self._field

    def changed(self, blocked: BoolGrid) -> bool:
        """Whether ``blocked`` differs from the mask of the last solve (terminal cells included)."""
        return not np.array_equal(np.asarray(blocked, dtype=bool), self._mask)

    def resolve(self, blocked: BoolGrid, start: tuple[float, float], defer_remedy: bool = False) -> Replan:
        """The field on ``blocked`` to the goal for a robot at ``start`` [m], warm-started from the
        current field, its source where :attr:`source` says; ``Replan(None, ms)`` when the goal is
        cut off from ``start``.  ``defer_remedy``:
        the flatness remedy waits until :meth:`Deferred.apply` or :attr:`field` asks for it
        (:mod:`hpfviz.field.deferred`)."""
        t0 = time.perf_counter()
        grid = self._field.grid
        blocked = np.asarray(blocked, dtype=bool)
        self._mask = blocked.copy()
        if self._goal_key != (self.goal, self.radius):  # the goal's cells, kept while goal and radius are
            self._goal_key = (self.goal, self.radius)
            self._goal_cells = terminal_cells(grid, self.goal, self.radius)
            self._goal_disk = disk_cells(grid, self.goal, self.radius)
        mask = _cleared(blocked, self._goal_cells, grid, start)
        domain = _domain(~mask, self._goal_cells, self._goal_disk, terminal_cells(grid, start, self.radius))
        if domain is None:
            return Replan(None, 1e3 * (time.perf_counter() - t0))
        robot = start
        if self.source == "start" and self._source != robot:
            # the source stays where it was while it is joined to the goal (the robot's cell stays
            # cleared too, so the robot is in the domain); cut off, it moves to the robot
            kept = _cleared(mask, self._goal_cells, grid, self._source)
            joined = _domain(~kept, self._goal_cells, self._goal_disk, terminal_cells(grid, self._source, self.radius))
            if joined is not None and bool((joined & terminal_cells(grid, robot, self.radius)).any()):
                mask, domain, start = kept, joined, self._source
        self._source = start
        old = self._field  # its potential is the warm start; a pending remedy of it is dropped
        options = {"bc": old.bc, "terminal_radius": self.radius, "regions": old.regions,
                   "hierarchy": self.hierarchy, "remedy_cache": self.remedy, **self.options}
        if defer_remedy and options.get("flatness", "relative") == "relative":
            options["flatness"] = "none"
        else:
            defer_remedy = False
        # the flood above is the solve's domain when the solve's goal disk is the one flooded from
        shared = {"domain": domain} if options["terminal_radius"] == self.radius else {}
        try:
            new = solve(mask, grid, start, self.goal, warm=old, **{**options, **shared})
        except UserError:  # the robot's cells overlap the goal's: keep the first start as the source
            new = solve(plan_mask(blocked, grid, old.start, self.goal, self.radius), grid, old.start,
                        self.goal, warm=old, **options)
        d = defer(new, self.remedy) if defer_remedy else None
        if d is not None and not d.pending:  # nothing to remedy, or applied at once
            new, d = d.apply(), None
        self._field, self._deferred = new, d
        return Replan(new, 1e3 * (time.perf_counter() - t0), d)
