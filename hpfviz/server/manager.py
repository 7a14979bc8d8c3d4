"""The sessions of one lab server: creation under the cap, lookup by owner id or view-only token,
idle unloading, expiry, shutdown.  The manager owns what the sessions share -- the solve
executor, the simulation and heavy-validation slots, the upload folder, the database -- and
hands each session those, not itself.

Live and stored sessions
------------------------
Every session is in the :class:`~hpfviz.server.store.Store`; at most ``max_sessions`` of them are
*live* (in memory, with a viser scene).  A token of a stored session that is not live brings it
back (:meth:`SessionManager.resolve`): its newest scenario, revision counter, finished runs and
name.  When the live cap is reached, the least recently used live session without an open page
or a run in flight is unloaded (it stays stored) to make room.  Sessions are deleted from the
store when asked (``DELETE``), when unused for ``session_max_age_days``, or oldest first when
the stored bytes pass ``data_budget_mb``.
"""

from __future__ import annotations

import builtins
import contextlib
import logging
import secrets
import shutil
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError
from . import checks, memory
from .errors import CapacityError, SessionNotFound
from .journal import SessionJournal, load_scenario_json, restore_runs, scenario_json
from .map_access import UploadArea
from .ports import viser_ports
from .session import Session
from .settings import ServerSettings
from .slots import HeavySlots, SimSlots
from .store import DB_NAME, Store

log = logging.getLogger("hpfviz.server")

#: A session's "last used" time in the store is refreshed at most this often [s] by reads.
ACTIVE_MARK_S = 60.0
#: The store key of the teacher's token, and of the layout new sessions start on.
TEACHER_KEY, START_KEY = "teacher_token", "start_scenario"
#: Stored sessions are checked for expiry this often [s].
EXPIRY_PERIOD_S = 600.0


class SessionManager:
    """All sessions of one server.  ``scene_factory(viser_server | None) -> scene`` replaces
    :class:`hpfviz.server.scene.LabScene` (tests, headless)."""

    def __init__(self, settings: ServerSettings, scene_factory: Callable | None = None):
        self.settings = settings
        self.scene_factory = scene_factory
        self.executor = ThreadPoolExecutor(max_workers=2, thread_name_prefix="hpfviz-solve")
        self.sims = SimSlots(settings)
        #: heavy validations (grids over HEAVY_CELLS) of all sessions at once: one per core
        self.heavy = HeavySlots()
        data = settings.data_dir
        #: uploaded maps: in the data folder (they survive a restart), else a temp folder
        self.uploads = UploadArea(None if data is None else Path(data) / "uploads")
        self.store = Store(None if data is None else Path(data) / DB_NAME)
        cancelled = self.store.cancel_unfinished()
        if cancelled:
            log.info("%d runs were in flight when the server stopped: marked cancelled", cancelled)
        token = self.store.get_meta(TEACHER_KEY)
        if token is None:
            token = secrets.token_urlsafe(24)
            self.store.set_meta(TEACHER_KEY, token)
        #: the secret of the teacher's page (never part of a session's answers)
        self.teacher_token = token
        #: every session's edit rule (``Session.edit_rule``: the lab's assignment), None: none
        self.edit_rule: Callable[[Any, Any], None] | None = None
        self._sessions: dict[str, Session] = {}
        self._views: dict[str, str] = {}  # view-only token -> session id
        self._marked: dict[str, float] = {}  # session id -> when its store row was last marked used
        self._lock = threading.Lock()
        self._loading: dict[str, list] = {}  # session id -> [lock held while it is brought back, users]
        self._stop = threading.Event()
        self._reaper: threading.Thread | None = None

    # -- sessions ---------------------------------------------------------------------
    def create(self, scenario, blocked: np.ndarray | None = None) -> Session:
        """A new session on ``scenario`` (already validated; ``blocked``: the occupancy the
        validation computed, if any), stored before it is answered; its viser server starts here."""
        self.reap_idle()
        sid = secrets.token_urlsafe(9)
        session = self._new_session(sid, scenario, blocked)
        self.store.create_session(sid, session.view_id, scenario_json(scenario))
        try:
            self._go_live(session)
        except BaseException:
            self.store.delete_session(sid)
            raise
        return session

    def create_checked(self, scenario) -> Session:
        """:meth:`create` after validating ``scenario`` (caps, start/goal free and connected)."""
        return self.create(scenario, blocked=checks.validate_scenario(scenario, self.settings))

    def _new_session(self, sid: str, scenario, blocked, view_id: str | None = None) -> Session:
        session = Session(sid, scenario, self.settings, executor=self.executor, sims=self.sims, heavy=self.heavy,
                          uploads=self.uploads, blocked=blocked, journal=SessionJournal(self.store, sid),
                          view_id=view_id)
        session.edit_rule = self.edit_rule
        return session

    def _go_live(self, session: Session, evict: bool = False) -> None:
        """Count ``session`` among the live ones, start its scene and its first solve.  At the
        cap: 503, or (``evict``: a stored session coming back) unload the least recently used
        live session that has no page open and no run going."""
        evicted = []
        with self._lock:
            if len(self._sessions) >= self.settings.max_sessions:
                idle = sorted((x for x in self._sessions.values() if not x.events.subscribers and not x.running()),
                              key=lambda x: x.last_seen) if evict else []
                need = len(self._sessions) - self.settings.max_sessions + 1
                if len(idle) < need:
                    raise CapacityError(
                        f"the server already has {len(self._sessions)} sessions (max_sessions = "
                        f"{self.settings.max_sessions}); close one or restart with a larger --max-sessions", 503)
                for x in idle[:need]:
                    self._forget(x)
                    evicted.append(x)
            self._sessions[session.id] = session  # reserve the slot before the (slower) viser start
            self._views[session.view_id] = session.id
        for x in evicted:
            log.info("unloaded idle session %s to make room (it stays stored)", x.id)
            x.close(discard_uploads=False)
        try:
            if self.settings.viser:
                self._start_viser(session)
            elif self.scene_factory is not None:  # a scene without a viser server (tests, headless)
                session.attach_scene(self.scene_factory(None))
        except BaseException:
            with self._lock:
                self._forget(session)
            session.close()
            raise
        session.request_solve()

    def _forget(self, session: Session) -> None:
        """Drop ``session`` from the live maps (the caller holds ``_lock``)."""
        if self._sessions.get(session.id) is session:
            del self._sessions[session.id]
            self._views.pop(session.view_id, None)

    def _start_viser(self, session: Session) -> None:
        """The session's viser server: on loopback, answering only the lab's proxy (viserproxy)."""
        from .viserproxy import start_viser

        s = self.settings
        with self._lock:
            ports = (x.viser_port for x in self._sessions.values() if x.viser is not None)
            used = {p for p in ports if p is not None}
        server = None
        for port in viser_ports(s.viser_port, s.max_sessions, used):
            server = start_viser(port)
            if port == 0 or server.get_port() == port:
                break
            server.stop()  # viser moved on to another port: not ours to take
            server = None
        if server is None:
            raise CapacityError(f"no free viser port in {s.viser_port}..{s.viser_port + s.max_sessions - 1}", 503)
        server.gui.configure_theme(show_share_button=False)
        session.viser = server
        factory = self.scene_factory
        if factory is None:
            from .scene import LabScene

            def factory(srv):
                return LabScene(srv, max_arrows=s.max_arrows)

        session.attach_scene(factory(server))

    @contextlib.contextmanager
    def _load_lock(self, sid: str):
        """One thread at a time brings session ``sid`` back (others wait, then find it live)."""
        with self._lock:
            entry = self._loading.setdefault(sid, [threading.Lock(), 0])
            entry[1] += 1  # threads holding or waiting for it
        try:
            with entry[0]:
                yield
        finally:
            with self._lock:
                entry[1] -= 1
                if not entry[1]:
                    del self._loading[sid]

    def _load(self, sid: str) -> Session:
        """The stored session ``sid`` made live again (SessionNotFound if it is not stored)."""
        with self._load_lock(sid):
            with self._lock:
                live = self._sessions.get(sid)
            if live is not None and not live.closed:
                return live
            stored = self.store.load(sid)
            if stored is None:
                raise SessionNotFound(sid)
            scenario, blocked, fallback = self._stored_scenario(stored.scenario)
            session = self._new_session(sid, scenario, blocked, view_id=stored.view_id)
            session.restore(stored.revision, restore_runs(stored.runs, partial(self.store.scenario_at, sid)),
                            stored.student_name)
            if stored.maps:
                session.maps.restore(stored.maps)
            if fallback:  # the stored layout cannot be used any more: the one in force is recorded
                if session.journal is not None:
                    session.journal.revision(stored.revision + 1, scenario)
                session.restore(stored.revision + 1, session.runs, stored.student_name)
            self._go_live(session, evict=True)
            log.info("session %s loaded from the store (revision %d, %d runs)", sid, session.revision,
                     len(session.runs))
            return session

    def _stored_scenario(self, text: str):
        """``(scenario, occupancy or None, fallback)`` of a stored scenario; the server's default
        scenario (``fallback`` True) when it no longer loads (e.g. its map file is gone)."""
        try:
            scenario = load_scenario_json(text)
        except Exception as exc:  # noqa: BLE001 - logged, the session opens on the default
            log.warning("a stored scenario no longer loads (%s): the session opens on the default", exc)
            return self.start_scenario(), None, True
        try:
            return scenario, checks.validate_scenario(scenario, self.settings), False
        except (UserError, ValueError):
            return scenario, None, False  # its solve reports the problem, as for any edit

    def live(self, token: str) -> tuple[Session | None, bool]:
        """``(live session or None, read_only)`` for a token, without touching the store."""
        with self._lock:
            session = self._sessions.get(token)
            read_only = session is None
            if read_only:
                session = self._sessions.get(self._views.get(token, ""))
        if session is not None and session.closed:
            session = None
        return session, read_only

    def resolve(self, token: str) -> tuple[Session, bool]:
        """``(session, read_only)`` for an owner id or a view-only token, brought back from the
        store when it is not live (SessionNotFound for an unknown token)."""
        session, read_only = self.live(token)
        if session is None:
            found = self.store.find(token) if token else None
            if found is None:
                raise SessionNotFound(token)
            sid, read_only = found
            session = self._load(sid)
        session.touch()
        now = time.monotonic()
        if now - self._marked.get(session.id, -ACTIVE_MARK_S) >= ACTIVE_MARK_S:
            self._marked[session.id] = now
            self.store.mark_active(session.id)
        return session, read_only

    def get(self, sid: str) -> Session:
        """The session whose (owner) id is ``sid``."""
        session, read_only = self.resolve(sid)
        if read_only:
            raise SessionNotFound(sid)
        return session

    def delete(self, sid: str) -> None:
        """Close the session and delete it, its runs and its uploaded files from the store."""
        if self.store.find(sid) is None and self.live(sid)[0] is None:
            raise SessionNotFound(sid)
        self._delete_stored([sid])

    def _delete_stored(self, ids: list[str]) -> None:
        keys = [(self.store.maps_of(sid) or {}).get("key") for sid in ids]
        self.store.delete_sessions(ids)
        for sid, key in zip(ids, keys, strict=True):
            self._unload(sid, discard=True)
            if key:
                self.uploads.discard(key)

    def _unload(self, sid: str, discard: bool = False) -> bool:
        """Take the session out of memory (``discard``: its uploaded files go too)."""
        with self._lock:
            session = self._sessions.get(sid)
            if session is not None:
                self._forget(session)
            self._marked.pop(sid, None)
        if session is None:
            return False
        session.close(discard_uploads=discard)
        memory.release(collect=True)  # its field, scene and buffers are garbage: hand the pages back
        return True

    def list(self) -> list[Session]:
        """The live sessions."""
        with self._lock:
            return list(self._sessions.values())

    def set_student_name(self, session: Session, name: str | None) -> None:
        name = (name or "").strip() or None
        self.store.set_name(session.id, name)
        with session.lock:
            session.student_name = name
        session.events.publish("session", student_name=name)

    def reap_idle(self) -> builtins.list[str]:
        """Unload sessions unused for ``session_idle_s`` (an open event stream counts as use);
        they stay stored."""
        now = time.monotonic()
        gone = []
        for s in self.list():
            if s.events.subscribers:
                s.touch()
            elif now - s.last_seen > self.settings.session_idle_s and not s.running():
                gone.append(s.id)
        for sid in gone:
            if self._unload(sid):
                log.info("unloaded idle session %s (it stays stored)", sid)
        return gone

    def expire(self) -> builtins.list[str]:
        """Delete stored sessions older than ``session_max_age_days`` and, oldest first, those
        over ``data_budget_mb``; a session with a page open or a run going is kept."""
        s = self.settings
        keep = [x.id for x in self.list() if x.events.subscribers or x.running()]
        gone = self.store.expired(max_age_s=s.session_max_age_days * 86400.0,
                                  budget_bytes=int(s.data_budget_mb * 1024 * 1024), keep=keep)
        if gone:
            self._delete_stored(gone)
            log.info("expired %d sessions", len(gone))
        return gone

    # -- the teacher ------------------------------------------------------------------
    def start_scenario(self):
        """The scenario a new session opens on: the teacher's layout for new sessions, else the
        server's ``--scenario``."""
        from ..scenario import load_scenario

        pushed = self.store.get_meta(START_KEY)
        if pushed is not None:
            try:
                return load_scenario_json(pushed)
            except Exception as exc:  # noqa: BLE001 - logged, the server's default is used
                log.warning("the teacher's layout for new sessions no longer loads (%s)", exc)
        return load_scenario(self.settings.scenario)

    def set_start_scenario(self, scenario) -> None:
        self.store.set_meta(START_KEY, None if scenario is None else scenario_json(scenario))

    def has_start_scenario(self) -> bool:
        return self.store.get_meta(START_KEY) is not None

    def push_layout(self, scenario) -> int:
        """Make ``scenario`` (validated) every stored session's scenario (a new revision each;
        a live session re-solves and its pages reload it).  Returns how many changed."""
        count = 0
        for sid in self.store.session_ids():
            try:
                with self._load_lock(sid):  # a stored session is not brought back while it is written
                    live, _ = self.live(sid)
                    if live is None:
                        rev = self.store.latest_revision(sid)
                        if rev is None:
                            continue  # deleted meanwhile
                        self.store.add_revision(sid, rev + 1, scenario_json(scenario))
                if live is not None:
                    live.apply(scenario, enforce=False)  # the teacher's layout: no student rule applies
                count += 1
            except SessionNotFound:
                continue  # closed meanwhile
        return count

    def overview(self, checklist: Callable[[Any, int, builtins.list[dict]], Any] | None = None
                 ) -> builtins.list[dict]:
        """Every stored session as the teacher's page lists it (no owner ids: view tokens only);
        ``checklist(scenario, revision, runs)``: each session's ``checklist`` entry (the lab's
        assignment), else none."""
        live = {x.id: x for x in self.list()}
        out = []
        for row in self.store.summaries():
            session = live.get(row["id"])
            scenario = None
            if session is not None:
                with session.lock:
                    runs = [r.info() for r in session.runs.values()]
                    scenario, revision = session.scenario, session.revision
                state = "live" if session.events.subscribers else "idle"
            else:
                runs, state, revision = row["runs"], "stored", row["revision"]
            summary = None
            if checklist is not None:
                if scenario is None:
                    try:
                        scenario = load_scenario_json(row["scenario"])
                    except Exception:  # noqa: BLE001 - a stored layout that no longer loads has no checklist
                        scenario = None
                summary = None if scenario is None else checklist(scenario, revision, runs)
            out.append({
                "view_id": row["view_id"], "view_path": f"/?session={row['view_id']}&mode=view",
                "student_name": row["student_name"], "scenario_name": row["scenario_name"],
                "revision": row["revision"], "created": row["created"], "last_edit": row["last_edit"],
                "state": state, "runs": len(runs), "best": best_runs(runs), "checklist": summary,
            })
        return out

    # -- shared resources -------------------------------------------------------------
    def upload_root(self) -> Path:
        """The one private temp folder holding every session's upload folder."""
        return self.uploads.root()

    def scrub(self, text: str) -> str:
        """``text`` with the server's upload folders cut out of any path in it (error messages
        name an uploaded file as ``N/name``, as the API shows it)."""
        return self.uploads.scrub(text)

    @property
    def sims_running(self) -> int:
        return self.sims.running

    # -- lifecycle --------------------------------------------------------------------
    def start(self) -> None:
        """Start the idle reaper (checks every min(30 s, idle/4)); it expires stored sessions at
        once and every ``EXPIRY_PERIOD_S``."""
        if self._reaper is not None:
            return
        period = max(0.05, min(30.0, self.settings.session_idle_s / 4))

        def loop():
            next_expiry = 0.0
            while True:
                try:
                    if time.monotonic() >= next_expiry:
                        next_expiry = time.monotonic() + EXPIRY_PERIOD_S
                        self.expire()
                    self.reap_idle()
                except Exception:
                    log.exception("idle reaper")
                if self._stop.wait(period):
                    return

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
            s.close(discard_uploads=self.uploads.temporary)
        self.executor.shutdown(wait=False, cancel_futures=True)
        root = self.uploads.made
        if root is not None and self.uploads.temporary:
            shutil.rmtree(root, ignore_errors=True)
        self.store.close()


def best_runs(runs: list[dict]) -> dict | None:
    """The best of a session's runs for the teacher's table: how many reached, and the quickest
    one that reached (controller, settling time, path length, clearance)."""
    reached = [r for r in runs if r.get("status") == "reached"]
    if not runs:
        return None

    def settling(r):
        value = (r.get("metrics") or {}).get("settling_time_s")
        return value if isinstance(value, (int, float)) else float("inf")

    best = min(reached, key=settling) if reached else None
    m = (best or {}).get("metrics") or {}
    return {"reached": len(reached), "controller": best and best.get("controller"),
            "settling_time_s": m.get("settling_time_s"), "path_length_m": m.get("path_length_m"),
            "min_clearance_m": m.get("min_clearance_m")}
