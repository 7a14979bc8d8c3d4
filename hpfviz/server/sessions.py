"""Lab sessions: one user's scenario, field, runs and viser scene, and the manager of all of them.

Concurrency model
-----------------
* API handlers (uvicorn's thread pool) validate a *candidate* scenario first and swap it in
  only when it is valid, so a rejected edit never touches the session (``apply``).
* Every accepted edit bumps ``revision`` and asks for a re-solve.  At most one solve job per
  session is in flight (a shared executor, 2 workers by default); it waits ``debounce_s``,
  solves the newest scenario warm-started from the previous field, and loops while newer
  edits arrived meanwhile -- so a burst of edits costs one or two solves, never a queue.
* Runs are threads bounded by ``max_sims_per_session`` and ``max_sims_total``; each checks its
  session's cancel flag at every streamed chunk.  A new comparison, an edit of the scenario or
  closing the session cancels the runs in flight.
* The scene (:class:`hpfviz.server.scene.LabScene`) is only ever called from these worker
  threads, and a scene failure is logged, never propagated to the API.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import os
import re
import secrets
import shutil
import socket
import tempfile
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError
from . import engine, memory
from .events import EventBus
from .settings import ServerSettings

log = logging.getLogger("hpfviz.server")

#: Distinct trajectory colours (Okabe-Ito, colour-blind safe), cycled per comparison.
PALETTE = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000"]


class CapacityError(Exception):
    """A server-wide or per-session cap was hit (HTTP 429/503); the message names the cap."""

    def __init__(self, message: str, status_code: int = 429):
        super().__init__(message)
        self.status_code = status_code


class SessionNotFound(KeyError):
    pass


class StaleRevision(Exception):
    """An edit sent ``If-Match`` for a revision that is no longer the session's (HTTP 409); carries
    the current revision and scenario (as the API shows it) so the client can merge and retry."""

    def __init__(self, asked: str, revision: int, scenario: dict):
        super().__init__(
            f"If-Match: the scenario is at revision {revision}, not {asked} (someone else edited it); "
            "reload it, reapply your change and send it again")
        self.revision = revision
        self.scenario = scenario


class ReadOnlySession(Exception):
    """A mutating request (anything but GET/HEAD) made with a session's view-only token (HTTP 403)."""

    def __init__(self):
        super().__init__(
            "this is a view-only link: it may read the scenario, field and runs but not change them "
            "(ask the session's owner for the edit link)")


# --------------------------------------------------------------------------------- runs
class RunRecord:
    """One controller's run inside a comparison; samples arrive in chunks while it runs."""

    def __init__(self, run_id: str, controller: str, params: dict, robot: str, color: str, duration: float | None):
        self.id = run_id
        self.controller = controller
        self.params = params
        self.robot = robot
        self.color = color
        self.duration = duration
        self.status = "queued"
        self.error: str | None = None
        self.metrics: dict[str, Any] = {}
        self.result = None  # SimResult once finished
        self.t_now = 0.0
        self.samples = 0
        self._chunks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.thread: threading.Thread | None = None
        self.state_names: list[str] = []
        self.control_names: list[str] = []

    @property
    def finished(self) -> bool:
        return self.status not in ("queued", "running")

    def add_chunk(self, t: np.ndarray, states: np.ndarray, controls: np.ndarray) -> None:
        self._chunks.append((t, states, controls))
        self.samples += len(t)
        if len(t):
            self.t_now = float(t[-1])

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``t (T,)``, ``states (T, n)``, ``controls (T, m)`` recorded so far."""
        if self.result is not None:
            return self.result.t, self.result.states, self.result.controls
        if not self._chunks:
            return np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0))
        t, s, c = zip(*self._chunks)
        return np.concatenate(t), np.concatenate(s), np.concatenate(c)

    def finish(self, status: str, result=None, error: str | None = None) -> None:
        self.status = status
        self.error = error
        if result is not None:
            self.result = result
            self.metrics = dict(result.metrics)
            self.samples = len(result.t)
            self._chunks = []  # the result holds the arrays now
            if len(result.t):
                self.t_now = float(result.t[-1])

    def info(self) -> dict[str, Any]:
        progress = 1.0 if self.finished else (min(1.0, self.t_now / self.duration) if self.duration else 0.0)
        return {
            "id": self.id, "controller": self.controller, "params": self.params, "robot": self.robot,
            "color": self.color, "status": self.status, "progress": progress, "samples": self.samples,
            "t": self.t_now, "metrics": engine.jsonable(self.metrics), "error": self.error,
        }


class _Cancelled(Exception):
    pass


# ------------------------------------------------------------------------------ session
class Session:
    """One user's lab: scenario (validated), field (solved off the event loop), runs, scene."""

    def __init__(self, sid: str, scenario, manager: SessionManager, blocked: np.ndarray | None = None):
        self.id = sid
        #: the read-only token of the share link's view-only variant (never reveals ``id``)
        self.view_id = secrets.token_urlsafe(9)
        self.manager = manager
        self.settings: ServerSettings = manager.settings
        self.lock = threading.RLock()
        self.cond = threading.Condition(self.lock)
        #: held while an edit reads, validates and swaps the scenario (edits are atomic and serial)
        self._edit_lock = threading.Lock()
        self._edit_heavy = False  # the edit holding ``_edit_lock`` is a heavy validation
        self.scenario = scenario
        # (scenario, its occupancy) once validate_scenario passed it: the solve of that very
        # scenario skips a second layout check and rasterisation (None: solve_field checks)
        self._checked: tuple[Any, np.ndarray] | None = (scenario, blocked) if blocked is not None else None
        self.revision = 0
        self.field = None
        self.shown_field = None  # what the scene and the preview draw: ``field``, or a road's own field sampled
        # encoded replies of the hot read paths, valid while their inputs are the same objects
        # (a scenario or a field is never mutated, only replaced): see scenario_json, field_preview_json
        self._scenario_json: tuple[Any, int, bytes] | None = None
        self._preview_json: dict[tuple, tuple[Any, bytes]] = {}
        self.field_revision = -1
        self.field_error: str | None = None
        self._solving = False
        self.runs: OrderedDict[str, RunRecord] = OrderedDict()
        self._run_seq = 0
        self._cancel = threading.Event()
        self._unpaused = threading.Event()
        self._unpaused.set()
        self.events = EventBus()
        self.classic: dict[str, Any] = {"enabled": False, "planners": [], "revision": None}
        self.viser = None
        self.scene = None
        self.closed = False
        self._upload_dir: Path | None = None
        #: the folder of this session's uploads is named by this random key, never by ``id``
        self.upload_key = secrets.token_urlsafe(12)
        self._uploads = 0
        #: map names the API shows and accepts -> the files they stand for (uploads, the server's map)
        self._maps: dict[str, Path] = {}
        ref = getattr(scenario, "map", None)
        if ref is not None:
            self._maps[Path(ref.path).name] = Path(ref.path).resolve()
        self.created = self.last_seen = time.monotonic()

    # -- bookkeeping ------------------------------------------------------------------
    def touch(self) -> None:
        self.last_seen = time.monotonic()

    @property
    def viser_port(self) -> int | None:
        return self.viser.get_port() if self.viser is not None else None

    def info(self, view: bool = False) -> dict[str, Any]:
        """The session as its owner sees it, or (``view``) as the view-only link shows it: then
        ``id`` is the read-only token and the owner's id appears nowhere.

        The scene is served by the lab itself at ``viser_path`` (a websocket proxy that checks
        the token); ``viser_port`` is the session's viser server, which listens on loopback and
        answers only that proxy."""
        port = self.viser_port
        host = self.settings.host
        shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
        token = self.view_id if view else self.id
        view_path = f"/?session={self.view_id}&mode=view"
        viser_path = f"/viser/{token}/" if port else None
        return {
            "id": token,
            "viser_url": f"http://{shown}:{self.settings.port}{viser_path}" if port else None,
            "viser_path": viser_path,
            "viser_port": port,
            "share_path": view_path if view else f"/?session={self.id}",
            "view_path": view_path,
            "read_only": view,
            "revision": self.revision,
            "scenario_name": self.scenario.name,
        }

    def _scene(self, method: str, *args, **kwargs) -> None:
        """Call the scene, never letting a drawing problem reach the API or a worker."""
        scene = self.scene
        if scene is None or self.closed:
            return
        try:
            getattr(scene, method)(*args, **kwargs)
        except Exception:
            log.exception("scene.%s failed in session %s", method, self.id)

    # -- cached replies ----------------------------------------------------------------
    def scenario_json(self) -> tuple[int, bytes]:
        """``(revision, scenario as JSON bytes)``, encoded once per accepted edit."""
        with self.lock:
            scenario, rev = self.scenario, self.revision
            cached = self._scenario_json
            if cached is not None and cached[0] is scenario and cached[1] == rev:
                return rev, cached[2]
        data = self.public_json(scenario)
        with self.lock:
            if self.scenario is scenario:
                self._scenario_json = (scenario, rev, data)
        return rev, data

    def field_preview_json(self, rev: int, field, size: int, arrows: int, compute: bool = True) -> bytes | None:
        """The page's field preview (:func:`engine.field_preview` + revision, stats) as JSON bytes,
        computed once per field and picture size (the page polls it); ``compute=False``: None
        unless it is cached (a cheap look-up for the event loop)."""
        key = (rev, size, arrows)
        with self.lock:
            shown = self.shown_field if self.field is field and self.shown_field is not None else field
            hit = self._preview_json.get(key)
            if hit is not None and hit[0] is field:
                return hit[1]
        if not compute:
            return None
        out = engine.field_preview(shown, max_side=size, arrows_side=arrows)  # a road: its own field
        out.update(revision=rev, ready=True, error=None, stats=engine.field_json(field))
        data = engine.json_bytes(out)
        with self.lock:
            if any(f is not field for f, _ in self._preview_json.values()) or len(self._preview_json) >= 8:
                self._preview_json.clear()  # only the newest field's pictures are kept
            self._preview_json[key] = (field, data)
        return data

    # -- maps the API may name ------------------------------------------------------------
    def map_name(self, path: str | Path) -> str:
        """The name the API shows for the map file ``path`` (never a server path): ``N/file``
        for the N-th upload of this session, the file name for the server's own map."""
        real = Path(path).resolve()
        with self.lock:
            for name, p in self._maps.items():
                if p == real:
                    return name
        return real.name

    def resolve_map(self, name: str) -> str | None:
        """The file a map name of an API body stands for, or None when this session may not read
        it (only its own uploads and the map it started on are known)."""
        with self.lock:
            p = self._maps.get(str(name))
        return None if p is None else str(p)

    def public(self, scenario) -> Any:
        """``scenario`` as the API shows it: a map's path replaced by its name (no validation,
        so the file is not read again)."""
        ref = getattr(scenario, "map", None)
        if ref is None:
            return scenario
        return scenario.model_copy(update={"map": ref.model_copy(update={"path": self.map_name(ref.path)})})

    def public_json(self, scenario) -> bytes:
        return self.public(scenario).model_dump_json(by_alias=True).encode()

    def new_upload_folder(self) -> tuple[Path, str]:
        """A fresh folder for one upload request and the name prefix (``N/``) its files get."""
        with self.lock:
            if self.closed:
                raise SessionNotFound(self.id)
            if self._upload_dir is None:
                self._upload_dir = self.manager.upload_root() / self.upload_key
                self._upload_dir.mkdir(mode=0o700)
            self._uploads += 1
            n = self._uploads
        folder = self._upload_dir / str(n)
        folder.mkdir(mode=0o700)
        return folder, f"{n}/"

    def register_upload(self, name: str, path: Path) -> None:
        with self.lock:
            self._maps[name] = Path(path).resolve()

    # -- edits ------------------------------------------------------------------------
    def validate(self, candidate) -> np.ndarray:
        """Raise (pydantic ValidationError / UserError) unless ``candidate`` may replace the layout;
        returns its occupancy ``(ny, nx)`` bool (rasterised for the check, reused by the solve).

        A ``map`` may only name a file uploaded to this session (``POST .../map``) or the map
        the session started on: the API never reads other files of the server."""
        ref = getattr(candidate, "map", None)
        if ref is not None:
            path = Path(ref.path).resolve()
            with self.lock:
                known = path in self._maps.values()
            if not known:
                raise UserError("map.path: only a map uploaded to this session (POST /api/sessions/{id}/map) may be used")
        return validate_scenario(candidate, self.settings)

    def edit(self, make: Callable[[Any], Any], if_match: str | None = None, hint=None) -> tuple[int, Any]:
        """Atomic read-modify-write of the scenario: ``make(current)`` returns the candidate, which
        is validated and swapped in while this session's edit lock is held, so concurrent edits
        never lose each other.  ``if_match`` (an ``If-Match`` header): StaleRevision unless it
        names the current revision.  Returns ``(revision, scenario)``.

        Validations of one session run one at a time; a heavy one (a grid over ``HEAVY_CELLS``)
        is refused with 429 while another heavy one runs, and every edit waits at most
        ``EDIT_WAIT_S`` for its turn (429 after that).  ``hint``: the candidate, when the caller
        has it already (it tells a heavy edit before the lock is taken)."""
        heavy_hint = _heavy(hint if hint is not None else self.scenario, self.settings)
        if not self._edit_lock.acquire(blocking=False):
            if heavy_hint and self._edit_heavy:
                raise CapacityError(
                    "another large edit of this session is being validated (one at a time for grids over "
                    f"{HEAVY_CELLS} cells); try again when it is answered")
            if not self._edit_lock.acquire(timeout=EDIT_WAIT_S):
                raise CapacityError(f"this session's edits are queued for more than {EDIT_WAIT_S:g} s; try again shortly")
        try:
            with self.lock:
                if self.closed:
                    raise SessionNotFound(self.id)
                current, rev = self.scenario, self.revision
            check_if_match(if_match, rev, lambda: json.loads(self.public_json(current)))
            candidate = make(current)
            heavy = _heavy(candidate, self.settings)
            self._edit_heavy = heavy
            with self.manager.heavy_slot(heavy):
                try:
                    blocked = self.validate(candidate)
                except BaseException:
                    if heavy:
                        memory.release()
                    raise
            with self.lock:
                if self.closed:
                    raise SessionNotFound(self.id)
                self.scenario = candidate
                self._checked = (candidate, blocked)
                self.revision += 1
                rev = self.revision
        finally:
            self._edit_heavy = False
            self._edit_lock.release()
        if heavy:
            memory.release()  # the rasterisation's temporaries
        self.cancel_runs()
        self.events.publish("scenario", revision=rev)
        self.request_solve()
        return rev, candidate

    def apply(self, candidate, if_match: str | None = None) -> int:
        """Validate ``candidate`` and make it the session's scenario; returns the new revision.

        On any validation error the exception propagates and the current layout is kept."""
        return self.edit(lambda _current: candidate, if_match, hint=candidate)[0]

    def apply_patch(self, patch: dict) -> int:
        """Apply a partial edit ``{"start": [x, y]}``, ``{"goal": ...}``, ``{"obstacles": [...]}``
        (what the scene's in-scene editing sends through ``on_edit``) to the current scenario."""

        def make(current):
            data = current.model_dump()
            data.update(patch)
            return type(current).model_validate(data)

        return self.edit(make)[0]

    def _on_scene_edit(self, patch: dict) -> None:
        """An in-scene drag.  Only the session's edit token reaches viser's drag handlers (the
        lab's websocket proxy drops drags and GUI writes of view-only connections)."""
        try:
            self.apply_patch(dict(patch))
        except Exception as exc:  # noqa: BLE001 - shown to the user, layout kept
            msg = self.manager.scrub(engine.error_message(exc))  # shown to every viewer: no server paths
            self._scene("set_message", msg, "error")
            self.events.publish("error", message=msg)
            with self.lock:
                scenario = self.scenario
            self._scene("set_layout", scenario)  # snap the dragged marker back

    # -- field ------------------------------------------------------------------------
    def _on_classic(self, state: dict) -> None:
        """The classic planners' paths and metrics of the layout on screen (or off): kept for
        ``GET .../classic`` and sent to the page as a ``classic`` event."""
        with self.lock:
            self.classic = {**state, "revision": self.revision}
        self.events.publish("classic", **self.classic)

    def set_classic(self, enabled: bool) -> dict:
        """The page's "classic planners" toggle: the scene plans (in the background) and draws,
        and reports back through :meth:`_on_classic`."""
        if self.scene is None or not hasattr(self.scene, "set_classic"):
            raise CapacityError("classic planners are drawn by the 3D scene, which this session does not have",
                                status_code=409)
        self._scene("set_classic", bool(enabled))
        with self.lock:
            return dict(self.classic)

    def request_solve(self) -> None:
        with self.lock:
            if self._solving or self.closed:
                return
            self._solving = True
        self.manager.executor.submit(self._solve_job)

    def _solve_job(self) -> None:
        try:
            if self.settings.debounce_s:
                time.sleep(self.settings.debounce_s)
            while True:
                with self.lock:
                    if self.closed:
                        return
                    rev, scenario, warm = self.revision, self.scenario, self.field
                    checked = self._checked
                blocked = checked[1] if checked is not None and checked[0] is scenario else None
                self.events.publish("solving", revision=rev)
                t0 = time.perf_counter()
                last = [t0]

                def progress(iteration, residual, rev=rev, last=last, t0=t0):
                    now = time.perf_counter()
                    if now - last[0] >= 0.2:  # long solves report 5 times a second
                        last[0] = now
                        self.events.publish("solve-progress", revision=rev, iteration=int(iteration),
                                            residual=float(residual), elapsed_s=now - t0)

                try:
                    field, error = engine.solve(scenario, warm=warm, method=self.settings.solve_method,
                                                progress=progress, blocked=blocked), None
                except Exception as exc:
                    field, error = None, self.manager.scrub(engine.error_message(exc))
                    if not isinstance(exc, (UserError, ValueError)):
                        log.exception("solve failed in session %s", self.id)
                wall = time.perf_counter() - t0
                shown = engine.display_field(scenario, field) if field is not None else None
                if _heavy(scenario, self.settings):
                    memory.release()  # the solver's temporaries
                with self.lock:
                    if self.revision != rev:
                        continue  # a newer edit arrived while solving: solve that one
                    if field is not None:
                        self.field, self.field_error, self.shown_field = field, None, shown
                    else:
                        self.field_error = error
                    self.field_revision = rev
                    self.cond.notify_all()
                self._scene("set_layout", scenario)
                if field is not None:
                    self._scene("set_field", shown, scenario)
                    self._scene("set_message", f"field solved in {wall * 1e3:.0f} ms", "info")
                    self.events.publish("field", revision=rev, ok=True, wall_s=wall, stats=engine.field_json(field))
                else:
                    self._scene("set_message", error, "error")
                    self.events.publish("field", revision=rev, ok=False, error=error)
                with self.lock:
                    if self.revision == rev or self.closed:
                        return
        finally:
            with self.lock:
                self._solving = False
                self.cond.notify_all()
            if self.closed:
                memory.release()  # a solve that outlived its session: its arrays are garbage now
            # an edit may have slipped in between the last check and clearing the flag
            with self.lock:
                stale = not self.closed and self.field_revision != self.revision
            if stale:
                self.request_solve()

    def current_field(self, timeout: float = 120.0):
        """``(revision, field)`` of the current scenario, waiting for the solve in flight (or
        starting one); UserError with the solver's message when the layout cannot be solved."""
        deadline = time.monotonic() + timeout
        while True:
            with self.cond:
                if self.closed:
                    raise SessionNotFound(self.id)
                if self.field_revision == self.revision and not self._solving:
                    if self.field_error is not None:
                        raise UserError(self.field_error)
                    return self.revision, self.field
                if self._solving:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        raise CapacityError(f"the field solve did not finish within {timeout:g} s", 503)
                    self.cond.wait(min(left, 0.5))
                    continue
            self.request_solve()

    async def await_field(self, timeout: float = 120.0):
        """:meth:`current_field` for async handlers: waits without holding a worker thread
        (a burst of requests on a session whose field is being re-solved never starves the
        server's thread pool)."""
        deadline = time.monotonic() + timeout
        while True:
            with self.lock:
                if self.closed:
                    raise SessionNotFound(self.id)
                ready = self.field_revision == self.revision and not self._solving
            if ready:
                return self.current_field(timeout=1.0)
            if not self._solving:
                self.request_solve()
            if time.monotonic() > deadline:
                raise CapacityError(f"the field solve did not finish within {timeout:g} s", 503)
            await asyncio.sleep(0.02)

    # -- runs -------------------------------------------------------------------------
    def start_runs(self, request, field=None) -> list[RunRecord]:
        """Start one run per requested controller (a comparison); returns their records.

        Validates every controller and parameter first (UserError naming the bad one); then
        cancels the comparison in flight, reserves simulation slots (CapacityError when a cap
        is hit) and starts the threads."""
        s = self.settings
        if len(request.controllers) > s.max_controllers_per_run:
            raise UserError(f"controllers: at most {s.max_controllers_per_run} per comparison")
        if request.duration is not None and request.duration > s.max_run_duration_s:
            raise UserError(f"duration: {request.duration:g} s exceeds this server's cap of {s.max_run_duration_s:g} s")
        check_run_timing(request, s)
        specs = [engine.check_controller(c.controller, c.params) for c in request.controllers]
        if field is None:
            _, field = self.current_field()
        with self.lock:
            scenario = self.scenario
        for i, spec in enumerate(specs):
            if spec["robot"] != scenario.robot.kind:
                raise UserError(
                    f"controllers[{i}]: {spec['name']} drives a {spec['robot']} robot but the scenario's robot is "
                    f"{scenario.robot.kind!r} (change robot.kind or pick a {scenario.robot.kind} controller)")
        self.cancel_runs(join=True)
        n = len(specs)
        self.manager.reserve_sims(self, n)
        records = []
        try:
            with self.lock:
                self._cancel = threading.Event()
                self._unpaused.set()
                cancel = self._cancel
                for i, (choice, spec) in enumerate(zip(request.controllers, specs)):
                    self._run_seq += 1
                    rid = f"r{self._run_seq}"
                    color = choice.color or PALETTE[i % len(PALETTE)]
                    rec = RunRecord(rid, spec["name"], spec["params"], spec["robot"], color,
                                    engine.default_duration(request.duration, s.max_run_duration_s))
                    self.runs[rid] = rec
                    records.append(rec)
                self._trim_history()
        except BaseException:
            self.manager.release_sims(self, n)
            raise
        self._scene("clear_runs")
        self._scene("begin_runs", [
            {"id": r.id, "controller": r.controller, "color": r.color, "robot": r.robot, "params": r.params}
            for r in records  # params: the scene's energy plot needs the raw gain K
        ])
        self.events.publish("runs", runs=[r.info() for r in records])
        for rec in records:
            rec.thread = threading.Thread(
                target=self._run_job, args=(rec, scenario, field, request, cancel),
                name=f"hpfviz-run-{self.id}-{rec.id}", daemon=True,
            )
            rec.thread.start()
        return records

    def _trim_history(self) -> None:
        while len(self.runs) > self.settings.run_history:
            oldest = next((k for k, r in self.runs.items() if r.finished), None)
            if oldest is None:
                break
            del self.runs[oldest]

    def _run_job(self, rec: RunRecord, scenario, field, request, cancel: threading.Event) -> None:
        s = self.settings
        period = 1.0 / s.stream_hz
        wall0 = time.monotonic()
        last_pub = 0.0

        def on_chunk(t, states, controls, extra=None):
            nonlocal last_pub
            if cancel.is_set() or self.closed:
                raise _Cancelled
            if not self._unpaused.is_set():
                while not self._unpaused.wait(0.1):
                    if cancel.is_set() or self.closed:
                        raise _Cancelled
            if extra and "state_names" in extra:
                rec.state_names, rec.control_names = extra["state_names"], extra["control_names"]
            rec.add_chunk(t, states, controls)
            self._scene("push_samples", rec.id, t, states, controls, extra)
            if request.speed and len(t):  # pace: simulated time tracks wall time x speed
                ahead = float(t[-1]) / request.speed - (time.monotonic() - wall0)
                if ahead > 0:
                    cancel.wait(ahead)
            now = time.monotonic()
            if now - last_pub >= period:
                last_pub = now
                self.events.publish("run", run=rec.info())

        rec.status = "running"
        try:
            result = engine.run_streaming(
                scenario, field, rec.controller, rec.params, duration=rec.duration, dt=request.dt,
                max_samples=s.max_run_samples, chunk_s=period if request.speed else None, on_chunk=on_chunk,
            )
        except _Cancelled:
            rec.finish("cancelled")
        except Exception as exc:
            if not isinstance(exc, (UserError, ValueError)):
                log.exception("run %s failed in session %s", rec.id, self.id)
            rec.finish("error", error=self.manager.scrub(engine.error_message(exc)))
        else:
            if cancel.is_set():
                rec.finish("cancelled")
            else:
                rec.finish(result.status, result=result)
        finally:
            self.manager.release_sims(self, 1)
        self._scene("finish_run", rec.id, rec.status, engine.jsonable(rec.metrics))
        self.events.publish("run", run=rec.info())

    def cancel_runs(self, join: bool = False, timeout: float = 5.0) -> None:
        with self.lock:
            self._cancel.set()
            self._unpaused.set()
            threads = [r.thread for r in self.runs.values() if r.thread is not None and not r.finished]
        if join:
            for th in threads:
                if th is not threading.current_thread():
                    th.join(timeout)

    def stream_closed(self) -> None:
        """An event stream (a page) of this session closed: when it was the last one and no
        page reconnects within ``leave_grace_s``, the runs in flight are cancelled (the user
        left).  API-only clients never open a stream, so their runs are never cancelled here."""
        if self.events.subscribers or self.closed:
            return

        def check():
            if not self.events.subscribers and not self.closed and self.running():
                log.info("session %s: last page left, cancelling its runs", self.id)
                self.cancel_runs()

        timer = threading.Timer(self.settings.leave_grace_s, check)
        timer.daemon = True
        timer.start()

    def set_paused(self, paused: bool) -> None:
        (self._unpaused.clear if paused else self._unpaused.set)()
        self.events.publish("paused", paused=paused)

    @property
    def paused(self) -> bool:
        return not self._unpaused.is_set()

    def clear_runs(self) -> None:
        self.cancel_runs(join=True)
        with self.lock:
            self.runs = OrderedDict((k, r) for k, r in self.runs.items() if not r.finished)
        self._scene("clear_runs")
        self.events.publish("runs", runs=[])

    def running(self) -> int:
        with self.lock:
            return sum(1 for r in self.runs.values() if not r.finished)

    # -- lifecycle --------------------------------------------------------------------
    def close(self) -> None:
        with self.lock:
            if self.closed:
                return
            self.closed = True
            self.cond.notify_all()
        self.cancel_runs(join=True, timeout=2.0)
        self.events.close()
        close_scene = getattr(self.scene, "close", None)
        if callable(close_scene):
            try:
                close_scene()  # its flush ticker
            except Exception:
                log.exception("closing the scene of session %s", self.id)
        if self.viser is not None:
            try:
                self.viser.stop()
            except Exception:
                log.exception("stopping viser of session %s", self.id)
        self.scene = None
        # a closed session sits in reference cycles (its scene's callbacks, viser's handles) until
        # the cyclic collector runs, which can take long: drop its large arrays now
        with self.lock:
            self.field = self.shown_field = self._checked = self._scenario_json = None
            self._preview_json = {}
            self.runs = OrderedDict()
        self.viser = None
        if self._upload_dir is not None:
            shutil.rmtree(self._upload_dir, ignore_errors=True)


# ------------------------------------------------------------------------------ manager
class SessionManager:
    """All sessions of one server: creation under the cap, lookup, idle reaping, shutdown."""

    def __init__(self, settings: ServerSettings, scene_factory: Callable | None = None):
        self.settings = settings
        self.scene_factory = scene_factory
        self.executor = ThreadPoolExecutor(max_workers=2, thread_name_prefix="hpfviz-solve")
        self._sessions: dict[str, Session] = {}
        self._views: dict[str, str] = {}  # view-only token -> session id
        self._lock = threading.Lock()
        self._sims_total = 0
        self._sims: dict[str, int] = {}
        self._stop = threading.Event()
        self._reaper: threading.Thread | None = None
        self._upload_root: Path | None = None
        #: heavy validations (grids over HEAVY_CELLS) of all sessions at once: one per core
        self._heavy = threading.BoundedSemaphore(max(1, min(4, os.cpu_count() or 1)))

    # -- sessions ---------------------------------------------------------------------
    def create(self, scenario, blocked: np.ndarray | None = None) -> Session:
        """A new session on ``scenario`` (already validated; ``blocked``: the occupancy the
        validation computed, if any); its viser server starts here."""
        self.reap_idle()
        with self._lock:
            if len(self._sessions) >= self.settings.max_sessions:
                raise CapacityError(
                    f"the server already has {len(self._sessions)} sessions (max_sessions = "
                    f"{self.settings.max_sessions}); close one or restart with a larger --max-sessions", 503)
            sid = secrets.token_urlsafe(9)
            session = Session(sid, scenario, self, blocked=blocked)
            self._sessions[sid] = session  # reserve the slot before the (slower) viser start
            self._views[session.view_id] = sid
        try:
            if self.settings.viser:
                self._start_viser(session)
            elif self.scene_factory is not None:  # a scene without a viser server (tests, headless)
                self._attach_scene(session, self.scene_factory(None))
        except BaseException:
            with self._lock:
                self._sessions.pop(sid, None)
                self._views.pop(session.view_id, None)
            session.close()
            raise
        session.request_solve()
        return session

    def create_checked(self, scenario) -> Session:
        """:meth:`create` after validating ``scenario`` (caps, start/goal free and connected)."""
        return self.create(scenario, blocked=validate_scenario(scenario, self.settings))

    def _start_viser(self, session: Session) -> None:
        """The session's viser server: on loopback, answering only the lab's proxy (viserproxy)."""
        from .viserproxy import start_viser

        server = None
        for port in self._viser_ports():
            server = start_viser(port)
            if port == 0 or server.get_port() == port:
                break
            server.stop()  # viser moved on to another port: not ours to take
            server = None
        if server is None:
            raise CapacityError(
                f"no free viser port in {self.settings.viser_port}..{self.settings.viser_port + self.settings.max_sessions - 1}",
                503)
        server.gui.configure_theme(show_share_button=False)
        session.viser = server
        factory = self.scene_factory
        if factory is None:
            from .scene import LabScene

            factory = lambda srv: LabScene(srv, max_arrows=self.settings.max_arrows)
        self._attach_scene(session, factory(server))

    @staticmethod
    def _attach_scene(session: Session, scene) -> None:
        session.scene = scene
        try:
            scene.on_edit = session._on_scene_edit
            scene.on_classic = session._on_classic
        except AttributeError:
            pass
        session._scene("set_layout", session.scenario)

    def _viser_ports(self):
        base = self.settings.viser_port
        if base == 0:
            yield 0
            return
        with self._lock:
            used = {s.viser_port for s in self._sessions.values() if s.viser is not None}
        for port in range(base, min(65536, base + self.settings.max_sessions)):
            if port not in used and port_free("127.0.0.1", port):
                yield port

    def get(self, sid: str) -> Session:
        """The live session whose (owner) id is ``sid``."""
        with self._lock:
            session = self._sessions.get(sid)
        if session is None or session.closed:
            raise SessionNotFound(sid)
        session.touch()
        return session

    def resolve(self, token: str) -> tuple[Session, bool]:
        """``(session, read_only)`` for an owner id or a view-only token (SessionNotFound otherwise)."""
        with self._lock:
            session = self._sessions.get(token)
            read_only = session is None
            if read_only:
                session = self._sessions.get(self._views.get(token, ""))
        if session is None or session.closed:
            raise SessionNotFound(token)
        session.touch()
        return session, read_only

    def delete(self, sid: str) -> None:
        with self._lock:
            session = self._sessions.pop(sid, None)
            if session is not None:
                self._views.pop(session.view_id, None)
        if session is None:
            raise SessionNotFound(sid)
        session.close()
        memory.release(collect=True)  # its field, scene and buffers are garbage: hand the pages back

    def list(self) -> list[Session]:
        with self._lock:
            return list(self._sessions.values())

    def reap_idle(self) -> list[str]:
        """Close sessions unused for ``session_idle_s`` (an open event stream counts as use)."""
        now = time.monotonic()
        gone = []
        for s in self.list():
            if s.events.subscribers:
                s.touch()
            elif now - s.last_seen > self.settings.session_idle_s:
                gone.append(s.id)
        for sid in gone:
            try:
                self.delete(sid)
                log.info("closed idle session %s", sid)
            except SessionNotFound:
                pass
        return gone

    def upload_root(self) -> Path:
        """The one private temp folder holding every session's upload folder."""
        with self._lock:
            if self._upload_root is None:
                self._upload_root = Path(tempfile.mkdtemp(prefix="hpfviz-uploads-"))
            return self._upload_root

    def scrub(self, text: str) -> str:
        """``text`` with the server's upload folders cut out of any path in it (error messages
        name an uploaded file as ``N/name``, as the API shows it)."""
        root = self._upload_root
        if root is None or not text:
            return text
        return re.sub(re.escape(str(root)) + r"/[A-Za-z0-9_-]+/", "", text).replace(str(root), "<uploads>")

    @contextlib.contextmanager
    def heavy_slot(self, heavy: bool):
        """One of the server's heavy-validation slots for a heavy edit (429 when every slot
        stays busy for ``EDIT_WAIT_S``); a light edit needs none."""
        if not heavy:
            yield
            return
        if not self._heavy.acquire(timeout=EDIT_WAIT_S):
            raise CapacityError("the server is validating other large edits; try again shortly")
        try:
            yield
        finally:
            self._heavy.release()

    # -- simulation slots -------------------------------------------------------------
    def reserve_sims(self, session: Session, n: int) -> None:
        s = self.settings
        with self._lock:
            mine = self._sims.get(session.id, 0)
            if mine + n > s.max_sims_per_session:
                raise CapacityError(
                    f"this session may run {s.max_sims_per_session} simulations at once ({mine} running, {n} asked)")
            if self._sims_total + n > s.max_sims_total:
                raise CapacityError(
                    f"the server runs {self._sims_total} simulations (max_sims_total = {s.max_sims_total}); try again shortly")
            self._sims[session.id] = mine + n
            self._sims_total += n

    def release_sims(self, session: Session, n: int) -> None:
        with self._lock:
            self._sims[session.id] = max(0, self._sims.get(session.id, 0) - n)
            if not self._sims[session.id]:
                del self._sims[session.id]
            self._sims_total = max(0, self._sims_total - n)

    @property
    def sims_running(self) -> int:
        with self._lock:
            return self._sims_total

    # -- lifecycle --------------------------------------------------------------------
    def start(self) -> None:
        """Start the idle reaper (checks every min(30 s, idle/4))."""
        if self._reaper is not None:
            return
        period = max(0.05, min(30.0, self.settings.session_idle_s / 4))

        def loop():
            while not self._stop.wait(period):
                try:
                    self.reap_idle()
                except Exception:
                    log.exception("idle reaper")

        self._reaper = threading.Thread(target=loop, name="hpfviz-reaper", daemon=True)
        self._reaper.start()

    def end_streams(self) -> None:
        """End every session's event streams (each gets a ``closed`` event): the server stops."""
        for s in self.list():
            s.events.close()

    def shutdown(self) -> None:
        """Cancel every run, stop every viser server, free the ports."""
        self._stop.set()
        with self._lock:
            sessions = list(self._sessions.values())
            self._sessions.clear()
            self._views.clear()
        for s in sessions:
            s.close()
        self.executor.shutdown(wait=False, cancel_futures=True)
        if self._upload_root is not None:
            shutil.rmtree(self._upload_root, ignore_errors=True)


# ------------------------------------------------------------------------------ edit limits
#: A grid over this many cells makes an edit "heavy": one heavy validation per session at a time.
HEAVY_CELLS = 256 * 256
#: Longest wait [s] of an edit for its session's (or the server's) validation slot before 429.
EDIT_WAIT_S = 10.0
#: CPU budget of one edit's rasterisation: cells plus rows/columns crossed by polygon edges
#: (``Scenario.raster_work``); about a second of one core at the budget.
RASTER_BUDGET = 12_000_000
#: Polygon vertices of one scenario in the lab (the start/goal containment test walks them all).
MAX_POLYGON_VERTICES = 20_000


def _heavy(scenario, settings: ServerSettings) -> bool:
    try:
        g = scenario.grid()
    except Exception:  # noqa: BLE001 - validation reports it
        return False
    return g.nx * g.ny > HEAVY_CELLS


def check_run_timing(request, settings: ServerSettings) -> None:
    """UserError (422) naming the field and the cap when a run's ``duration`` / ``dt`` exceed the
    simulator's caps (MAX_STEPS steps): refused up front, not accepted and failed later."""
    from .. import limits, sim

    if request.duration is not None and request.duration > settings.max_run_duration_s:
        raise UserError(f"duration: {request.duration:g} s exceeds this server's cap of {settings.max_run_duration_s:g} s")
    duration = engine.default_duration(request.duration, settings.max_run_duration_s)
    dt = sim.DEFAULT_DT_S if request.dt is None else request.dt
    if dt > duration:
        raise UserError(f"dt: {dt:g} s is longer than the duration {duration:g} s")
    steps = math.ceil(duration / dt - 1e-9)
    if steps > limits.MAX_STEPS:
        raise UserError(
            f"dt: {dt:g} s gives {steps} steps over the {duration:g} s horizon, over the step cap MAX_STEPS = "
            f"{limits.MAX_STEPS}; use dt >= {duration / limits.MAX_STEPS:.3g} s or a shorter duration")


def parse_if_match(value: str | None) -> list[str] | None:
    """The revisions an ``If-Match`` header names (``"5"``, ``W/"5"``, ``5``, lists); None for
    absent or ``*`` (any revision)."""
    if value is None or value.strip() in ("", "*"):
        return None
    out = []
    for part in value.split(","):
        tag = part.strip().removeprefix("W/").strip().strip('"')
        out.append(tag)
    return out


def check_if_match(if_match: str | None, revision: int, current: Callable[[], dict]) -> None:
    """StaleRevision unless ``if_match`` (an If-Match header) is absent or names ``revision``."""
    tags = parse_if_match(if_match)
    if tags is not None and str(revision) not in tags:
        raise StaleRevision(if_match.strip(), revision, current())


def etag(revision: int) -> str:
    """The ETag of a scenario revision (the revision number, quoted)."""
    return f'"{revision}"'


def validate_scenario(scenario, settings: ServerSettings) -> np.ndarray:
    """The server's checks on a scenario before it is used: the interactive grid cap, then
    :meth:`Scenario.check_layout` (start/goal outside obstacles, goal reachable).  Returns the
    occupancy ``(ny, nx)`` bool it rasterised, so the solve of this scenario need not redo it
    (``solve_field(scenario, checked=True, blocked=...)``)."""
    grid = scenario.grid()
    if grid.nx * grid.ny > settings.max_cells:
        raise UserError(
            f"world: grid {grid.nx}x{grid.ny} = {grid.nx * grid.ny} cells exceeds this server's cap of "
            f"{settings.max_cells} cells (raise world.resolution)"
        )
    vertices = sum(len(o.points) for o in scenario.obstacles if o.kind == "polygon")
    if vertices > MAX_POLYGON_VERTICES:
        raise UserError(f"obstacles: {vertices} polygon vertices in total, over this server's cap of "
                        f"{MAX_POLYGON_VERTICES} per scenario")
    work = scenario.raster_work()
    if work > RASTER_BUDGET:
        from ..scenario.raster import work_budget_message

        raise UserError(work_budget_message(work, RASTER_BUDGET, grid))
    blocked = scenario.occupancy()
    scenario.check_layout(blocked=blocked)
    return blocked


def port_free(host: str, port: int) -> bool:
    """True when ``host:port`` can be bound right now (TCP)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError:
            return False
    return True
