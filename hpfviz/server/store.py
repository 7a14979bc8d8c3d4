"""The lab's durable state: one SQLite file (standard library ``sqlite3``, WAL journal).

What is stored
--------------
* ``sessions``: id (the owner's edit token), view-only token, the student's name, when it was
  created, last edited and last used (an edit, a run or a page opening it);
* ``revisions``: every accepted scenario of a session (the newest ``max_revisions`` are kept),
  as the full scenario JSON, so the scenario in force and the undo history survive a restart;
* ``runs``: each run a session asked for (controller, parameters, colour, status, metrics, the
  scenario revision it runs on) and, once finished, its trajectory as an ``.npz`` of float32
  arrays (``encode_result``) and, for a sensed or moving-world run, its ``history`` (re-plans,
  belief changes, field frames: ``hpfviz.server.sensedhistory``, at most 1 MiB a run);
* ``meta``: the server's own keys (the teacher's token, the layout new sessions start on).

Writes are one transaction each and return after their commit: a caller answers a request only
after its change is in the file.  ``synchronous=NORMAL`` in WAL mode means a committed
transaction survives the process being killed (the OS holds the written pages); a power cut may
lose the last transactions, never corrupt the file.

The schema carries its version in ``PRAGMA user_version``; :data:`MIGRATIONS` brings a file of
any older version up to :data:`SCHEMA_VERSION`, one function per step, each in a transaction.

``path=None`` keeps the database in memory (the library default: a lab created from Python
without a data folder writes nothing to disk).
"""

from __future__ import annotations

import io
import json
import sqlite3
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: File name of the database inside the data folder.
DB_NAME = "hpfviz-lab.sqlite3"
#: Statuses of a run that has not finished (they come back ``cancelled`` after a restart).
UNFINISHED = ("queued", "running")


def _v1(db: sqlite3.Connection) -> None:
    db.execute("CREATE TABLE sessions (id TEXT PRIMARY KEY, view_id TEXT NOT NULL UNIQUE, "
               "created REAL NOT NULL, last_edit REAL NOT NULL)")
    db.execute("CREATE TABLE revisions (session_id TEXT NOT NULL REFERENCES sessions(id) ON DELETE CASCADE, "
               "revision INTEGER NOT NULL, scenario TEXT NOT NULL, created REAL NOT NULL, "
               "PRIMARY KEY (session_id, revision))")
    db.execute("CREATE TABLE runs (session_id TEXT NOT NULL REFERENCES sessions(id) ON DELETE CASCADE, "
               "run_id TEXT NOT NULL, seq INTEGER NOT NULL, status TEXT NOT NULL, info TEXT NOT NULL, "
               "request TEXT NOT NULL, trajectory BLOB, created REAL NOT NULL, finished REAL, "
               "PRIMARY KEY (session_id, run_id))")


def _v2(db: sqlite3.Connection) -> None:
    """The student's name, the last use (for expiry by age) and the server's own keys."""
    db.execute("ALTER TABLE sessions ADD COLUMN student_name TEXT")
    db.execute("ALTER TABLE sessions ADD COLUMN last_active REAL")
    db.execute("UPDATE sessions SET last_active = last_edit")
    db.execute("CREATE INDEX sessions_by_activity ON sessions (last_active)")
    db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")


def _v3(db: sqlite3.Connection) -> None:
    """A session's uploaded maps (the map names it may use and its upload folder's key)."""
    db.execute("ALTER TABLE sessions ADD COLUMN maps TEXT")


def _v4(db: sqlite3.Connection) -> None:
    """The scenario revision each run ran on (NULL for runs recorded before: unknown)."""
    db.execute("ALTER TABLE runs ADD COLUMN revision INTEGER")


def _v5(db: sqlite3.Connection) -> None:
    """A sensed or moving-world run's history (NULL for other runs and runs recorded before)."""
    db.execute("ALTER TABLE runs ADD COLUMN history BLOB")


#: ``MIGRATIONS[k]`` turns a version-``k`` file into version ``k + 1`` (version 0: an empty file).
MIGRATIONS: list[Callable[[sqlite3.Connection], None]] = [_v1, _v2, _v3, _v4, _v5]
SCHEMA_VERSION = len(MIGRATIONS)


@dataclass
class StoredRun:
    run_id: str
    seq: int
    status: str
    info: dict[str, Any]
    request: dict[str, Any]
    trajectory: bytes | None
    revision: int | None = None
    history: bytes | None = None


@dataclass
class StoredSession:
    id: str
    view_id: str
    student_name: str | None
    created: float
    last_edit: float
    last_active: float
    revision: int
    scenario: str
    maps: dict | None = None
    runs: list[StoredRun] = field(default_factory=list)


def encode_result(result) -> bytes:
    """A finished run's :class:`hpfviz.sim.SimResult` as a compact ``.npz``: the series as
    float32, the rest (status, events, metrics, names) as one JSON string.  A run that
    re-planned (``result.history``) keeps its times as float64: the belief route finds the sample
    at or before a time t by them, and float32 times would move it by one sample at the re-plan
    times themselves."""
    from .engine import jsonable

    arrays = {"t": result.t, "states": result.states, "controls": result.controls}
    for name in ("energy", "energy_work", "clearance"):
        value = getattr(result, name, None)
        if value is not None:
            arrays[name] = value
    meta = {
        "status": result.status, "events": result.events, "metrics": result.metrics,
        "controller": result.controller, "params": result.params, "state_names": list(result.state_names),
        "control_names": list(result.control_names), "model": result.model, "dt": result.dt,
        "method": result.method,
    }
    buf = io.BytesIO()
    packed: dict[str, Any] = {k: np.asarray(v, dtype=np.float32) for k, v in arrays.items()}
    if getattr(result, "history", None) is not None:
        packed["t"] = np.asarray(result.t, dtype=np.float64)
    packed["meta"] = np.array(json.dumps(jsonable(meta)))
    np.savez_compressed(buf, **packed)
    return buf.getvalue()


def decode_result(blob: bytes):
    """The :class:`hpfviz.sim.SimResult` :func:`encode_result` stored (series as float64 again)."""
    from ..sim.result import SimResult

    with np.load(io.BytesIO(blob), allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        series = {k: np.asarray(z[k], dtype=float) for k in z.files if k != "meta"}
    return SimResult(
        t=series["t"], states=series["states"], controls=series["controls"], status=meta["status"],
        events=meta["events"], metrics=meta["metrics"], controller=meta["controller"], params=meta["params"],
        state_names=tuple(meta["state_names"]), control_names=tuple(meta["control_names"]),
        model=meta.get("model", ""), dt=meta.get("dt"), method=meta.get("method", "rk4"),
        energy=series.get("energy"), energy_work=series.get("energy_work"), clearance=series.get("clearance"),
    )


class Store:
    """The lab's database.  One connection shared by the server's threads, one writer at a
    time (a lock); every public method is one transaction.  ``clock``: wall time [s] (tests
    pass a fake one); ``max_revisions``: scenario revisions kept per session."""

    def __init__(self, path: str | Path | None, *, clock: Callable[[], float] = time.time, max_revisions: int = 200):
        self.path = None if path is None else Path(path)
        self.clock = clock
        self.max_revisions = max_revisions
        self._lock = threading.RLock()
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(":memory:" if self.path is None else str(self.path), check_same_thread=False,
                                   isolation_level=None)
        self._db.execute("PRAGMA foreign_keys = ON")
        if self.path is not None:
            self._db.execute("PRAGMA auto_vacuum = INCREMENTAL")  # takes effect on a new file only
            self._db.execute("PRAGMA journal_mode = WAL")
            self._db.execute("PRAGMA synchronous = NORMAL")
        self.migrate()

    # -- schema -----------------------------------------------------------------------
    @property
    def version(self) -> int:
        return int(self._db.execute("PRAGMA user_version").fetchone()[0])

    def migrate(self) -> None:
        """Bring the file up to :data:`SCHEMA_VERSION`, one migration (one transaction) at a time."""
        with self._lock:
            version = self.version
            if version > SCHEMA_VERSION:
                raise RuntimeError(f"{self.path}: schema version {version} is newer than this hpfviz "
                                   f"({SCHEMA_VERSION}); upgrade hpfviz or use another --data-dir")
            for step in range(version, SCHEMA_VERSION):
                with self._tx():
                    MIGRATIONS[step](self._db)
                    self._db.execute(f"PRAGMA user_version = {step + 1}")

    def _tx(self):
        return _Transaction(self._db, self._lock)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # -- sessions -----------------------------------------------------------------------
    def create_session(self, sid: str, view_id: str, scenario_json: str, student_name: str | None = None) -> None:
        now = self.clock()
        with self._tx() as db:
            db.execute("INSERT INTO sessions (id, view_id, created, last_edit, last_active, student_name) "
                       "VALUES (?, ?, ?, ?, ?, ?)", (sid, view_id, now, now, now, student_name))
            db.execute("INSERT INTO revisions VALUES (?, 0, ?, ?)", (sid, scenario_json, now))

    def find(self, token: str) -> tuple[str, bool] | None:
        """``(session id, read_only)`` of an owner id or a view-only token, None if unknown."""
        with self._lock:
            row = self._db.execute("SELECT id, id != ? FROM sessions WHERE id = ? OR view_id = ?",
                                   (token, token, token)).fetchone()
        return None if row is None else (row[0], bool(row[1]))

    def load(self, sid: str) -> StoredSession | None:
        """A session with its newest scenario and its runs (oldest first)."""
        with self._lock:
            row = self._db.execute(
                "SELECT s.id, s.view_id, s.student_name, s.created, s.last_edit, s.last_active, r.revision, "
                "r.scenario, s.maps FROM sessions s JOIN revisions r ON r.session_id = s.id WHERE s.id = ? "
                "ORDER BY r.revision DESC LIMIT 1", (sid,)).fetchone()
            if row is None:
                return None
            runs = self._db.execute("SELECT run_id, seq, status, info, request, trajectory, revision, history "
                                    "FROM runs WHERE session_id = ? ORDER BY seq", (sid,)).fetchall()
        sid_, view_id, name, created, last_edit, last_active, revision, scenario, maps = row
        out = StoredSession(sid_, view_id, name, created, last_edit, last_active, revision, scenario,
                            maps=json.loads(maps) if maps else None)
        out.runs = [StoredRun(r[0], r[1], r[2], json.loads(r[3]), json.loads(r[4]), r[5], r[6], r[7]) for r in runs]
        return out

    def revisions(self, sid: str, limit: int = 100) -> list[tuple[int, str]]:
        """The newest ``limit`` kept revisions ``(revision, scenario JSON)``, oldest first."""
        with self._lock:
            rows = self._db.execute("SELECT revision, scenario FROM revisions WHERE session_id = ? "
                                    "ORDER BY revision DESC LIMIT ?", (sid, limit)).fetchall()
        return rows[::-1]

    def scenario_at(self, sid: str, revision: int) -> str | None:
        with self._lock:
            row = self._db.execute("SELECT scenario FROM revisions WHERE session_id = ? AND revision = ?",
                                   (sid, revision)).fetchone()
        return None if row is None else row[0]

    def add_revision(self, sid: str, revision: int, scenario_json: str) -> None:
        """Record an accepted edit (and drop revisions older than the newest ``max_revisions``)."""
        now = self.clock()
        with self._tx() as db:
            db.execute("INSERT INTO revisions VALUES (?, ?, ?, ?)", (sid, revision, scenario_json, now))
            db.execute("UPDATE sessions SET last_edit = ?, last_active = ? WHERE id = ?", (now, now, sid))
            db.execute("DELETE FROM revisions WHERE session_id = ? AND revision <= ?",
                       (sid, revision - self.max_revisions))

    def latest_revision(self, sid: str) -> int | None:
        with self._lock:
            row = self._db.execute("SELECT MAX(revision) FROM revisions WHERE session_id = ?", (sid,)).fetchone()
        return None if row is None else row[0]

    def set_name(self, sid: str, name: str | None) -> None:
        with self._tx() as db:
            db.execute("UPDATE sessions SET student_name = ? WHERE id = ?", (name, sid))

    def set_maps(self, sid: str, maps: dict) -> None:
        with self._tx() as db:
            db.execute("UPDATE sessions SET maps = ? WHERE id = ?", (json.dumps(maps), sid))

    def maps_of(self, sid: str) -> dict | None:
        with self._lock:
            row = self._db.execute("SELECT maps FROM sessions WHERE id = ?", (sid,)).fetchone()
        return json.loads(row[0]) if row and row[0] else None

    def mark_active(self, sid: str) -> None:
        with self._tx() as db:
            db.execute("UPDATE sessions SET last_active = ? WHERE id = ?", (self.clock(), sid))

    def delete_session(self, sid: str) -> None:
        with self._tx() as db:
            db.execute("DELETE FROM sessions WHERE id = ?", (sid,))

    def session_ids(self) -> list[str]:
        with self._lock:
            return [r[0] for r in self._db.execute("SELECT id FROM sessions ORDER BY created")]

    # -- runs -------------------------------------------------------------------------
    def add_runs(self, sid: str, runs: Iterable[tuple[str, int, dict]], request: dict) -> None:
        """Record the runs of a comparison as asked (``(run id, seq, info)``), before they start;
        ``info["revision"]``: the scenario revision they run on."""
        now = self.clock()
        req = json.dumps(request)
        with self._tx() as db:
            db.executemany("INSERT OR REPLACE INTO runs (session_id, run_id, seq, status, info, request, created, "
                           "revision) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                           [(sid, rid, seq, info["status"], json.dumps(info), req, now, info.get("revision"))
                            for rid, seq, info in runs])
            db.execute("UPDATE sessions SET last_active = ? WHERE id = ?", (now, sid))

    def finish_run(self, sid: str, run_id: str, info: dict, trajectory: bytes | None,
                   history: bytes | None = None) -> None:
        with self._tx() as db:
            db.execute("UPDATE runs SET status = ?, info = ?, trajectory = ?, history = ?, finished = ? "
                       "WHERE session_id = ? AND run_id = ?",
                       (info["status"], json.dumps(info), trajectory, history, self.clock(), sid, run_id))

    def delete_runs(self, sid: str, run_ids: Iterable[str]) -> None:
        with self._tx() as db:
            db.executemany("DELETE FROM runs WHERE session_id = ? AND run_id = ?", [(sid, r) for r in run_ids])

    def cancel_unfinished(self) -> int:
        """Runs in flight when the server stopped: ``cancelled`` now (returns how many)."""
        marks = ",".join("?" * len(UNFINISHED))
        with self._tx() as db:
            rows = db.execute(f"SELECT session_id, run_id, info FROM runs WHERE status IN ({marks})",
                              UNFINISHED).fetchall()
            for sid, rid, info in rows:
                data = {**json.loads(info), "status": "cancelled"}
                db.execute("UPDATE runs SET status = 'cancelled', info = ?, finished = ? "
                           "WHERE session_id = ? AND run_id = ?", (json.dumps(data), self.clock(), sid, rid))
        return len(rows)

    # -- overview, expiry, meta -----------------------------------------------------------
    def summaries(self) -> list[dict[str, Any]]:
        """One row per stored session for the teacher: tokens, name, times, revision, scenario
        name, its scenario (JSON text), runs (status, metrics and revision of each, newest last)."""
        with self._lock:
            rows = self._db.execute(
                "SELECT s.id, s.view_id, s.student_name, s.created, s.last_edit, s.last_active, r.revision, "
                "r.scenario FROM sessions s JOIN revisions r ON r.session_id = s.id AND r.revision = "
                "(SELECT MAX(revision) FROM revisions WHERE session_id = s.id) ORDER BY s.created").fetchall()
            runs = self._db.execute("SELECT session_id, info, revision FROM runs ORDER BY session_id, seq").fetchall()
        by_session: dict[str, list[dict]] = {}
        for sid, info, revision in runs:
            by_session.setdefault(sid, []).append({**json.loads(info), "revision": revision})
        out = []
        for sid, view_id, name, created, last_edit, last_active, rev, scenario in rows:
            try:
                scenario_name = json.loads(scenario).get("name")
            except ValueError:
                scenario_name = None
            out.append({"id": sid, "view_id": view_id, "student_name": name, "created": created,
                        "last_edit": last_edit, "last_active": last_active, "revision": rev,
                        "scenario_name": scenario_name, "scenario": scenario, "runs": by_session.get(sid, [])})
        return out

    def sizes(self) -> dict[str, int]:
        """Bytes each session holds (scenario revisions, run records, trajectories and histories)."""
        with self._lock:
            rows = self._db.execute(
                "SELECT s.id, COALESCE((SELECT SUM(LENGTH(scenario)) FROM revisions WHERE session_id = s.id), 0) "
                "+ COALESCE((SELECT SUM(LENGTH(info) + LENGTH(request) + COALESCE(LENGTH(trajectory), 0) "
                "+ COALESCE(LENGTH(history), 0)) "
                "FROM runs WHERE session_id = s.id), 0) FROM sessions s").fetchall()
        return {sid: int(n) for sid, n in rows}

    def expired(self, *, max_age_s: float | None, budget_bytes: int | None, keep: Iterable[str] = ()) -> list[str]:
        """The sessions to delete: those unused for ``max_age_s``, then the least recently used
        ones until the stored bytes fit ``budget_bytes``; ``keep``: ids never picked (sessions
        with a page open)."""
        keep = set(keep)
        gone: list[str] = []
        with self._lock:
            order = self._db.execute("SELECT id, last_active FROM sessions ORDER BY last_active").fetchall()
            if max_age_s is not None:
                cutoff = self.clock() - max_age_s
                gone += [sid for sid, used in order if used < cutoff and sid not in keep]
            if budget_bytes is not None:
                sizes = self.sizes()
                total = sum(n for sid, n in sizes.items() if sid not in gone)
                for sid, _used in order:
                    if total <= budget_bytes:
                        break
                    if sid in keep or sid in gone:
                        continue
                    gone.append(sid)
                    total -= sizes.get(sid, 0)
        return gone

    def delete_sessions(self, ids: Iterable[str]) -> None:
        with self._tx() as db:
            db.executemany("DELETE FROM sessions WHERE id = ?", [(sid,) for sid in ids])
        if self.path is not None:
            with self._lock:
                self._db.execute("PRAGMA incremental_vacuum")  # hand the freed pages back

    def expire(self, *, max_age_s: float | None, budget_bytes: int | None, keep: Iterable[str] = ()) -> list[str]:
        """Delete what :meth:`expired` picks; returns the deleted ids."""
        with self._lock:
            gone = self.expired(max_age_s=max_age_s, budget_bytes=budget_bytes, keep=keep)
            if gone:
                self.delete_sessions(gone)
        return gone

    def get_meta(self, key: str) -> str | None:
        with self._lock:
            row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else row[0]

    def set_meta(self, key: str, value: str | None) -> None:
        with self._tx() as db:
            if value is None:
                db.execute("DELETE FROM meta WHERE key = ?", (key,))
            else:
                db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, value))


class _Transaction:
    """``with store._tx() as db``: the store's lock, ``BEGIN IMMEDIATE`` ... ``COMMIT`` (rolled
    back when the block raises)."""

    def __init__(self, db: sqlite3.Connection, lock: threading.RLock):
        self.db, self.lock = db, lock
        self.outer = False

    def __enter__(self) -> sqlite3.Connection:
        self.lock.acquire()
        self.outer = not self.db.in_transaction
        if self.outer:
            self.db.execute("BEGIN IMMEDIATE")
        return self.db

    def __exit__(self, kind, exc, tb) -> None:
        try:
            if self.outer:
                self.db.execute("ROLLBACK" if kind is not None else "COMMIT")
        finally:
            self.lock.release()
