"""What one session writes to the lab's :class:`~hpfviz.server.store.Store`, and how its runs
come back from it: the session calls its :class:`SessionJournal` at each accepted edit, at the
start of a comparison and at the end of each run; every call returns after the commit.

A sensed or moving-world run also leaves its history (:mod:`hpfviz.server.sensedhistory`); it
comes back with the lidar and the true world of the scenario revision the run ran on, so the
belief route answers after a restart what it answered before."""

from __future__ import annotations

import copy
import json
import logging
from collections import OrderedDict
from collections.abc import Callable, Iterable

from ..maps import Frame
from . import engine
from .runs import RunRecord
from .sensedhistory import decode_track, encode_track
from .store import Store, StoredRun, decode_result, encode_result

log = logging.getLogger("hpfviz.server")


def scenario_json(scenario) -> str:
    """A scenario as stored: the whole model, map paths as the server resolved them (its own
    encoding: the API's cached ``model_dump_json`` replies stay one encoding per edit)."""
    return json.dumps(scenario.model_dump(mode="json", by_alias=True), separators=(",", ":"))


def load_scenario_json(text: str):
    from ..scenario import Scenario

    return Scenario.model_validate_json(text)


class SessionJournal:
    """One session's writes to ``store``."""

    def __init__(self, store: Store, sid: str):
        self.store = store
        self.sid = sid

    def revision(self, revision: int, scenario) -> None:
        self.store.add_revision(self.sid, revision, scenario_json(scenario))

    def runs_started(self, records: Iterable[RunRecord], request) -> None:
        self.store.add_runs(self.sid, [(r.id, int(r.id.lstrip("r") or 0), stored_info(r))
                                       for r in records], request.model_dump(mode="json"))

    def run_finished(self, rec: RunRecord) -> None:
        blob = encode_result(rec.result) if rec.result is not None else None
        history = None
        if rec.sensing is not None:
            history, dropped = encode_track(rec.sensing)
            if history is None:
                log.warning("run %s: its history exceeds the store's cap; it is not kept", rec.id)
            elif dropped:
                log.info("run %s: %d field frames thinned out of its stored history (size cap)", rec.id, dropped)
        self.store.finish_run(self.sid, rec.id, stored_info(rec), blob, history)

    def runs_dropped(self, run_ids: Iterable[str]) -> None:
        ids = list(run_ids)
        if ids:
            self.store.delete_runs(self.sid, ids)

    def maps(self, state: dict) -> None:
        self.store.set_maps(self.sid, state)

    def active(self) -> None:
        self.store.mark_active(self.sid)


def stored_info(rec: RunRecord) -> dict:
    """What the store keeps of a run: its API info plus the ``frame`` ``[x, y, yaw]`` and the
    internal ``goal`` of the scenario it ran on (:func:`restore_runs` reads them back)."""
    info = engine.jsonable(rec.info())
    if rec.frame is not None:
        info["frame"] = [rec.frame.x, rec.frame.y, rec.frame.yaw]
    if rec.goal is not None:
        info["goal"] = list(rec.goal)
    return info


def _stored_frame(info: dict) -> Frame | None:
    f = info.get("frame")
    try:
        return None if f is None else Frame(*(float(v) for v in f[:3]))
    except (TypeError, ValueError):  # a damaged record shows in the session's current frame
        return None


class DurableRun(RunRecord):
    """A run record that is written to its session's journal as it finishes, before its final
    status shows anywhere (a client that saw it finished finds it again after a restart)."""

    journal: SessionJournal | None = None

    def finish(self, status: str, result=None, error: str | None = None) -> None:
        if self.journal is not None:
            final = copy.copy(self)
            RunRecord.finish(final, status, result, error)
            try:
                self.journal.run_finished(final)
            except Exception:  # noqa: BLE001 - the run's result still shows; it is not kept
                log.exception("run %s: recording its result failed", self.id)
        super().finish(status, result, error)


def _sensors(scenario_at: Callable[[int], str | None] | None):
    """``revision -> (lidar or None, world or None)`` of the scenario revision a run ran on,
    each revision read once; (None, None) when it is not kept or no longer loads."""
    from ..sim.sensed import world_of

    seen: dict[int | None, tuple] = {}

    def at(revision: int | None) -> tuple:
        if revision not in seen:
            seen[revision] = (None, None)
            text = None if revision is None or scenario_at is None else scenario_at(revision)
            if text is not None:
                try:
                    scenario = load_scenario_json(text)
                    sensor = getattr(scenario, "sensor", None)
                    seen[revision] = (None if sensor is None else sensor.to_spec(), world_of(scenario))
                except Exception:  # noqa: BLE001 - the run's belief still comes back, without rays
                    log.exception("revision %s: its scenario no longer gives a world", revision)
        return seen[revision]

    return at


def _history(row: StoredRun, revision: int | None, sensors):
    try:
        return decode_track(row.history, *sensors(revision)) if row.history is not None else None
    except Exception:  # noqa: BLE001 - a damaged blob loses that run's belief history, not the session
        log.exception("run %s: stored history unreadable", row.run_id)
        return None


def restore_runs(stored: list[StoredRun], scenario_at: Callable[[int], str | None] | None = None
                 ) -> OrderedDict[str, RunRecord]:
    """The run records a stored session had (a run that was in flight is ``cancelled``);
    ``scenario_at(revision)``: the session's scenario JSON of a revision (None when not kept),
    for the lidar and the world of a sensed run's history."""
    out: OrderedDict[str, RunRecord] = OrderedDict()
    sensors = _sensors(scenario_at)
    for row in stored:
        info = row.info
        revision = row.revision if row.revision is not None else info.get("revision")
        rec = RunRecord(row.run_id, info["controller"], info.get("params", {}), info.get("robot", ""),
                        info.get("color", "#000000"), None, revision=revision, frame=_stored_frame(info),
                        goal=info.get("goal"))
        status = row.status if row.status not in ("queued", "running") else "cancelled"
        result = None
        if row.trajectory is not None:
            try:
                result = decode_result(row.trajectory)
            except Exception:  # noqa: BLE001 - a damaged blob loses that run's samples, not the session
                log.exception("run %s: stored trajectory unreadable", row.run_id)
        rec.finish(status, result=result, error=info.get("error"))
        rec.sensing = _history(row, revision, sensors)
        if result is None:
            rec.metrics = dict(info.get("metrics") or {})
            rec.t_now = float(info.get("t") or 0.0)
        out[row.run_id] = rec
    return out
