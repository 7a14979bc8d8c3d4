"""The lab scene's plots (the Plots tab): one uPlot per quantity, one series per run.

Quantities (:data:`PLOTS`): distance to goal [m], the two control components, orientation
[rad], speed [m/s], energy [J/kg] (as derived in :mod:`hpfviz.server.runtrace`).  All share one
time grid that ends at the playhead; uPlot's x axis is UNIX time unless told otherwise.

A run that re-plans (a sensor, or moving obstacles) gets its re-plan times marked on the distance
plot: one more series per such run, drawn as points only, NaN except at its re-plan times (which
join the time grid, so each point lies on the run's line).  uPlot's auto-ranging does not survive
NaN, so these series are left out of it (``auto: False``); NaN draws nothing, and ``width = 0``
draws no line between the points.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import viser
import viser.uplot as vu

from .. import colormaps as cm

PLOT_CLIP = 1e6
"""Plotted values are clipped to +-PLOT_CLIP (a diverging run must not break the plot scales)."""
PLOTS = (  # key, title
    ("distance", "distance to goal [m]"),
    ("controls", "control components"),
    ("heading", "orientation [rad]"),
    ("speed", "speed [m/s]"),
    ("energy", "energy [J/kg]"),
)


def replan_marks(runs: list, counts: list[int], t_show: float,
                 replans: Mapping[str, Sequence[float]]) -> list[np.ndarray]:
    """Per run of ``runs`` that is a key of ``replans`` (slot order): its re-plan times [s] up
    to the playhead ``t_show``, and not after the last of its ``counts`` samples shown."""
    out = []
    for r, n in zip(runs, counts, strict=True):
        if r.id in replans:
            times = np.asarray(replans[r.id], dtype=float).reshape(-1)
            last = float(r.t[n - 1]) if n else -np.inf
            out.append(times[(times <= min(float(t_show), last) + 1e-9)])
    return out


def plot_data(runs: list, t_show: float, plot_points: int,
              replans: Mapping[str, Sequence[float]] | None = None) -> dict[str, tuple[np.ndarray, ...]]:
    """What the plots show at playhead ``t_show`` [s]: ``{plot key: (t (M,), y1 (M,), ...)}``
    on a common time grid for ``runs`` (RunTrace, in slot order); a run that ended holds its
    last value.  ``replans``: {run id: its re-plan times [s]}; each run named there adds a
    series to "distance", after the runs' own (module doc), and its shown re-plan times join the
    grid (M <= plot_points + the re-plans shown)."""
    tmax = max(float(t_show), 1e-3)
    counts = [int(np.searchsorted(r.t, t_show, side="right")) for r in runs]
    m = int(min(plot_points, max([2] + counts)))
    tg = np.linspace(0.0, tmax, m)
    marks = replan_marks(runs, counts, t_show, replans or {})
    if any(len(mk) for mk in marks):
        tg = np.union1d(tg, np.concatenate(marks))
        m = len(tg)
    out: dict[str, list] = {k: [tg] for k, _ in PLOTS}
    for r, n in zip(runs, counts, strict=True):
        d = r.derived
        for key, _ in PLOTS:
            cols = ([r.controls[:, 0], r.controls[:, 1]] if key == "controls" and r.controls is not None
                    and r.controls.shape[1] >= 2 else [d.get(key)] if key != "controls" else [None, None])
            for y in cols:
                if y is None or n == 0:
                    out[key].append(np.zeros(m))
                else:
                    yy = np.clip(np.nan_to_num(y[:n], nan=0.0), -PLOT_CLIP, PLOT_CLIP)  # diverging runs
                    out[key].append(np.interp(tg, r.t[:n], yy))
    marked = [(r, n) for r, n in zip(runs, counts, strict=True) if replans and r.id in replans]
    for (r, n), times in zip(marked, marks, strict=True):
        y = np.full(m, np.nan)
        d = r.derived.get("distance")
        if len(times) and d is not None:
            yy = np.clip(np.nan_to_num(d[:n], nan=0.0), -PLOT_CLIP, PLOT_CLIP)
            y[np.searchsorted(tg, times)] = np.interp(times, r.t[:n], yy)
        out["distance"].append(y)
    return {k: tuple(v) for k, v in out.items()}


class PlotPanel:
    """The uPlot handles (``handles``: plot key -> handle), created in ``tab`` on the first
    comparison and reused: later comparisons reassign ``series`` and ``data`` together
    (``server.atomic``), so a long session creates no GUI churn.

    ``plot_points``: samples per series (resampled); ``interval`` [s]: least wall time between
    two redraws while live (0: every flush).  ``stale``: the series labels changed, rebuild."""

    def __init__(self, server: viser.ViserServer, tab, *, plot_points: int, interval: float):
        self.server = server
        self.tab = tab
        self.plot_points = max(2, int(plot_points))
        self.interval = float(interval)
        self.handles: dict[str, viser.GuiUplotHandle] = {}
        self.stale = False
        self.marked: frozenset[str] = frozenset()  # runs whose re-plans the distance plot marks
        self.sig = None  # (playhead, samples per run, view) of the data on screen
        self.last = 0.0  # monotonic time of the last redraw

    def build(self, runs: list, marked: Sequence[str] = ()) -> None:
        """One plot per quantity with one series per run (two per run for the controls); the
        distance plot adds a re-plan series for each run whose id is in ``marked`` (the keys of
        the ``replans`` that :meth:`refresh` will be given)."""
        if not runs:
            return
        self.marked = frozenset(marked)
        x0 = np.array([0.0, 1e-3])
        with self.tab, self.server.atomic():
            for key, title in PLOTS:
                series = [vu.Series(label="t [s]")]
                if key == "controls":
                    for r in runs:
                        hexc = cm.to_hex(r.color)
                        series.append(vu.Series(label=f"{r.controller} {r.control_names[0]}", stroke=hexc, width=2))
                        series.append(vu.Series(label=f"{r.controller} {r.control_names[1]}", stroke=hexc, width=1.5,
                                                dash=(6.0, 4.0)))
                else:
                    for r in runs:
                        series.append(vu.Series(label=r.controller, stroke=cm.to_hex(r.color), width=2))
                if key == "distance":
                    for r in runs:
                        if r.id in self.marked:
                            hexc = cm.to_hex(r.color)
                            # hollow rings: dense re-plans stay apart from the line they sit on
                            series.append(vu.Series(label=f"{r.controller} re-plans", stroke=hexc, width=0,
                                                    auto=False, points={"show": True, "size": 7, "width": 1.5,
                                                                        "stroke": hexc, "fill": "#ffffff"}))
                data = (x0,) + tuple(np.zeros(2) for _ in series[1:])
                h = self.handles.get(key)
                if h is None:
                    self.handles[key] = self.server.gui.add_uplot(
                        data=data, series=tuple(series), title=title,
                        scales={"x": vu.Scale(time=False)}, aspect=2.0,
                    )
                else:
                    h.series = tuple(series)
                    h.data = data
                    h.visible = True

    def hide(self) -> None:
        """No runs: the plots hide (kept for reuse: removing GUI elements leaves tombstones in
        viser's buffer, which it drops only when a client connects)."""
        for h in self.handles.values():
            h.visible = False
        self.sig = None

    def refresh(self, runs: Callable[[], list], t_show: float, sig, now: float, follow: bool,
                replans: Callable[[], Mapping[str, Sequence[float]]] | None = None) -> bool:
        """Redraw at ``t_show`` when ``sig`` changed, at most every ``interval`` while live;
        ``runs()`` gives the runs in slot order, ``replans()`` the re-plan times of the runs
        :meth:`build` was told to mark.  True when a redraw is still owed (come back next tick)."""
        if not self.handles or sig == self.sig:
            return False
        if now - self.last >= self.interval or not follow:
            self.sig, self.last = sig, now
            data = plot_data(runs(), t_show, self.plot_points, replans() if replans is not None else None)
            for key, h in self.handles.items():
                h.data = data[key]
            return False
        return True
