"""A durable store of preference queries over segment pairs and their answers, shared by trainer and app.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021 (human feedback during skill execution); Lee,
Smith, Abbeel, "PEBBLE", ICML 2021 and Lee et al., "B-Pref", NeurIPS 2021 D&B (queries, "equal"
and skipped answers).

SQLite in WAL mode, one transaction per write, ``synchronous=FULL``: a query or answer that was
written survives the writing process being killed, and several processes (the trainer, a
labelling app) can use the file at once. Each query keeps both segments serialised
(:meth:`Segment.to_bytes`: states, skills, atomic observations, simulator states), so it can be
shown or re-used later. A pair is posted once per run; an answered query is never asked again.
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable
from contextlib import closing
from dataclasses import dataclass
from typing import Any

from sb3_skip.feedback.database import SQLiteStore
from sb3_skip.feedback.segment import Segment

#: The labels a preference can have: seg0 preferred, equal, seg1 preferred.
LABEL_VALUES: tuple[float, ...] = (0.0, 0.5, 1.0)


def check_label(label: float) -> float:
    """A preference label as a float in :data:`LABEL_VALUES`, or a ``ValueError``."""
    try:
        value = float(label)
    except (TypeError, ValueError):
        raise ValueError(f"A preference label must be one of {LABEL_VALUES}, got {label!r}.") from None
    if value not in LABEL_VALUES:
        raise ValueError(f"A preference label must be one of {LABEL_VALUES}, got {label!r}.")
    return value


_SCHEMA = """
CREATE TABLE IF NOT EXISTS preference_queries (
    id         INTEGER PRIMARY KEY AUTOINCREMENT,
    created_at REAL NOT NULL,
    run        TEXT NOT NULL,
    task       TEXT NOT NULL,
    priority   REAL NOT NULL DEFAULT 0,
    pair_key   TEXT NOT NULL,
    segment0   BLOB NOT NULL,
    segment1   BLOB NOT NULL,
    meta       TEXT NOT NULL DEFAULT '{}',
    status     TEXT NOT NULL DEFAULT 'open' CHECK (status IN ('open', 'answered', 'skipped')),
    UNIQUE (run, pair_key)
);
CREATE INDEX IF NOT EXISTS preference_queries_open ON preference_queries (status, task, priority);
CREATE TABLE IF NOT EXISTS preference_answers (
    query_id   INTEGER PRIMARY KEY REFERENCES preference_queries (id),
    label      REAL CHECK (label IS NULL OR label IN (0.0, 0.5, 1.0)),
    annotator  TEXT NOT NULL,
    created_at REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS preference_runs (
    run          TEXT PRIMARY KEY,
    task         TEXT NOT NULL,
    label_budget INTEGER,
    updated_at   REAL NOT NULL
);
"""


class QueryNotFound(ValueError):
    """No preference query has this id."""


class QueryClosed(ValueError):
    """The preference query was answered or skipped already (it is never asked again)."""


@dataclass
class StoredAnswer:
    """An answer: label 0 / 0.5 / 1, or None when the annotator skipped the query."""

    query_id: int
    label: float | None
    annotator: str
    created_at: float


@dataclass
class StoredQuery:
    """A query with its segments and, once answered, its answer."""

    id: int
    created_at: float
    run: str
    task: str
    priority: float
    seg0: Segment
    seg1: Segment
    meta: dict[str, Any]
    status: str
    label: float | None = None
    annotator: str | None = None


def _open_filter(task: str | None, run: str | None, prefix: str = "") -> tuple[str, list[str]]:
    """The WHERE clause (and its parameters) of the open queries, of one task and/or run if given."""
    clauses, params = [f"{prefix}status = 'open'"], []
    for column, value in (("task", task), ("run", run)):
        if value is not None:
            clauses.append(f"{prefix}{column} = ?")
            params.append(value)
    return " AND ".join(clauses), params


def pair_key(seg0: Segment, seg1: Segment) -> str:
    """The identity of a query: its two segments, in order."""
    return f"{seg0.key}|{seg1.key}"


class PreferenceStore(SQLiteStore):
    """Preference queries and answers in an SQLite file.

    :param path: the database file (created with its folder if missing)
    """

    SCHEMA = _SCHEMA

    # ------------------------------------------------------------------ writing

    @staticmethod
    def _insert_query(
        db: sqlite3.Connection, run: str, task: str, seg0: Segment, seg1: Segment, priority: float, meta: dict[str, Any] | None
    ) -> int:
        key = pair_key(seg0, seg1)
        row = db.execute("SELECT id FROM preference_queries WHERE run = ? AND pair_key = ?", (run, key)).fetchone()
        if row is not None:
            return int(row[0])
        priority = float(priority) if priority == priority else 0.0  # NaN (uniform sampling) -> 0
        info = {"seg0": seg0.key, "seg1": seg1.key, "true_returns": [seg0.true_return, seg1.true_return], **(meta or {})}
        cursor = db.execute(
            "INSERT INTO preference_queries (created_at, run, task, priority, pair_key, segment0, segment1, meta) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (time.time(), run, task, priority, key, seg0.to_bytes(), seg1.to_bytes(), json.dumps(info)),
        )
        return int(cursor.lastrowid)

    @staticmethod
    def _insert_answer(db: sqlite3.Connection, query_id: int, label: float | None, annotator: str) -> None:
        value = None if label is None else check_label(label)
        updated = db.execute(
            "UPDATE preference_queries SET status = ? WHERE id = ? AND status = 'open'",
            ("skipped" if value is None else "answered", int(query_id)),
        ).rowcount
        if updated == 0:
            exists = db.execute("SELECT status FROM preference_queries WHERE id = ?", (int(query_id),)).fetchone()
            if exists is None:
                raise QueryNotFound(f"No preference query with id {query_id}.")
            raise QueryClosed(f"Preference query {query_id} is already {exists[0]}; it is not asked again.")
        db.execute(
            "INSERT INTO preference_answers (query_id, label, annotator, created_at) VALUES (?, ?, ?, ?)",
            (int(query_id), value, annotator, time.time()),
        )

    def post(
        self, run: str, task: str, seg0: Segment, seg1: Segment, priority: float = 0.0, meta: dict[str, Any] | None = None
    ) -> int:
        """Add a query (committed before returning); the same pair in the same run gives its existing id.

        :param run: the training run asking
        :param task: what the annotator is told the task is
        :param seg0: first segment
        :param seg1: second segment
        :param priority: higher is shown first (the selection score)
        :param meta: extra JSON-serialisable facts about the query
        :return: the query id
        """
        with closing(self._connect()) as db, db:
            return self._insert_query(db, run, task, seg0, seg1, priority, meta)

    def answer(self, query_id: int, label: float | None, annotator: str) -> None:
        """Record the answer to an open query (committed before returning).

        :param query_id: the query
        :param label: 1 (segment 1 preferred), 0 (segment 0), 0.5 (equal) or None (skipped)
        :param annotator: who answered
        :raises ValueError: for an unknown query, a bad label or a query already answered or skipped
        """
        with closing(self._connect()) as db, db:
            self._insert_answer(db, query_id, label, annotator)

    def record(
        self,
        run: str,
        task: str,
        seg0: Segment,
        seg1: Segment,
        label: float | None,
        annotator: str,
        priority: float = 0.0,
        meta: dict[str, Any] | None = None,
    ) -> int:
        """Post a query and its answer in one transaction (a simulated teacher's answer).

        A pair already answered in this run keeps its first answer (it is not asked again).

        :return: the query id
        """
        with closing(self._connect()) as db, db:
            query_id = self._insert_query(db, run, task, seg0, seg1, priority, meta)
            status = db.execute("SELECT status FROM preference_queries WHERE id = ?", (query_id,)).fetchone()[0]
            if status == "open":
                self._insert_answer(db, query_id, label, annotator)
            return query_id

    # ------------------------------------------------------------------ reading

    _SELECT = (
        "SELECT q.id, q.created_at, q.run, q.task, q.priority, q.segment0, q.segment1, q.meta, q.status, "
        "a.label, a.annotator FROM preference_queries q LEFT JOIN preference_answers a ON a.query_id = q.id"
    )

    @staticmethod
    def _row(row: tuple) -> StoredQuery:
        return StoredQuery(
            id=int(row[0]),
            created_at=float(row[1]),
            run=row[2],
            task=row[3],
            priority=float(row[4]),
            seg0=Segment.from_bytes(row[5]),
            seg1=Segment.from_bytes(row[6]),
            meta=json.loads(row[7]),
            status=row[8],
            label=None if row[9] is None else float(row[9]),
            annotator=row[10],
        )

    def get(self, query_id: int) -> StoredQuery:
        """One query with its segments and answer."""
        with closing(self._connect()) as db:
            row = db.execute(f"{self._SELECT} WHERE q.id = ?", (int(query_id),)).fetchone()
        if row is None:
            raise QueryNotFound(f"No preference query with id {query_id}.")
        return self._row(row)

    def get_answer(self, query_id: int) -> StoredAnswer | None:
        """The answer of a query, or None while it is open."""
        with closing(self._connect()) as db:
            row = db.execute(
                "SELECT query_id, label, annotator, created_at FROM preference_answers WHERE query_id = ?", (int(query_id),)
            ).fetchone()
        if row is None:
            return None
        return StoredAnswer(int(row[0]), None if row[1] is None else float(row[1]), row[2], float(row[3]))

    def open_queries(self, task: str | None = None, run: str | None = None, limit: int | None = None) -> list[StoredQuery]:
        """Unanswered queries, highest priority first (what a labelling app shows next)."""
        where, params = _open_filter(task, run, "q.")
        sql = f"{self._SELECT} WHERE {where} ORDER BY q.priority DESC, q.id"
        if limit is not None:
            sql += f" LIMIT {int(limit)}"
        with closing(self._connect()) as db:
            return [self._row(r) for r in db.execute(sql, params)]

    def answered_queries(self, run: str | None = None, exclude: Iterable[int] = ()) -> list[StoredQuery]:
        """Answered or skipped queries (of one run), oldest first, leaving out the ids in ``exclude``."""
        excluded = set(int(i) for i in exclude)
        sql = "SELECT id FROM preference_queries WHERE status != 'open'"
        params: list[Any] = []
        if run is not None:
            sql += " AND run = ?"
            params.append(run)
        with closing(self._connect()) as db:
            ids = [int(r[0]) for r in db.execute(sql + " ORDER BY id", params) if int(r[0]) not in excluded]
            return [self._row(db.execute(f"{self._SELECT} WHERE q.id = ?", (i,)).fetchone()) for i in ids]

    def counts(self, run: str | None = None) -> dict[str, int]:
        """Number of queries by status (``open``, ``answered``, ``skipped``)."""
        sql = "SELECT status, COUNT(*) FROM preference_queries"
        params: tuple = ()
        if run is not None:
            sql += " WHERE run = ?"
            params = (run,)
        with closing(self._connect()) as db:
            found = dict(db.execute(sql + " GROUP BY status", params).fetchall())
        return {status: int(found.get(status, 0)) for status in ("open", "answered", "skipped")}

    def __len__(self) -> int:
        with closing(self._connect()) as db:
            return int(db.execute("SELECT COUNT(*) FROM preference_queries").fetchone()[0])

    # ------------------------------------------------------------------ for a labelling app

    def set_run(self, run: str, task: str, label_budget: int | None = None) -> None:
        """Record a run's task and label budget (shown as progress in a labelling app).

        :param run: the training run
        :param task: its task, as in its queries
        :param label_budget: the queries it may ask in all, or None when unknown
        """
        budget = None if label_budget is None else int(label_budget)
        with closing(self._connect()) as db, db:
            db.execute(
                "INSERT INTO preference_runs (run, task, label_budget, updated_at) VALUES (?, ?, ?, ?) "
                "ON CONFLICT(run) DO UPDATE SET task=excluded.task, label_budget=excluded.label_budget, "
                "updated_at=excluded.updated_at",
                (run, task, budget, time.time()),
            )

    def progress(self) -> list[dict[str, Any]]:
        """Per run (oldest first): ``run``, ``task``, ``label_budget`` (None when unknown) and the number
        of its queries ``open``, ``answered``, ``skipped`` and ``asked`` (all three)."""
        with closing(self._connect()) as db:
            known = db.execute("SELECT run, task, label_budget FROM preference_runs ORDER BY updated_at").fetchall()
            counted = db.execute(
                "SELECT run, task, status, COUNT(*) FROM preference_queries GROUP BY run, task, status ORDER BY MIN(id)"
            ).fetchall()
        runs: dict[str, dict[str, Any]] = {}
        for run, task, _, _ in counted:
            runs.setdefault(run, {"run": run, "task": task, "label_budget": None})
        for run, task, budget in known:
            runs.setdefault(run, {"run": run, "task": task, "label_budget": None}).update(task=task, label_budget=budget)
        for entry in runs.values():
            entry.update(open=0, answered=0, skipped=0)
        for run, _, status, count in counted:
            runs[run][status] = int(count)
        for entry in runs.values():
            entry["asked"] = entry["open"] + entry["answered"] + entry["skipped"]
        return list(runs.values())

    def open_query_ids(self, task: str | None = None, run: str | None = None) -> list[tuple[int, str, str, float, str]]:
        """``(id, run, task, priority, pair_key)`` of the open queries, highest priority first, without segments."""
        where, params = _open_filter(task, run)
        sql = f"SELECT id, run, task, priority, pair_key FROM preference_queries WHERE {where} ORDER BY priority DESC, id"
        with closing(self._connect()) as db:
            return [(int(r[0]), r[1], r[2], float(r[3]), r[4]) for r in db.execute(sql, params)]

    def query_summary(self, query_id: int) -> tuple[int, str, str, float, str, str]:
        """``(id, run, task, priority, pair_key, status)`` of one query, without its segments."""
        with closing(self._connect()) as db:
            row = db.execute(
                "SELECT id, run, task, priority, pair_key, status FROM preference_queries WHERE id = ?", (int(query_id),)
            ).fetchone()
        if row is None:
            raise QueryNotFound(f"No preference query with id {query_id}.")
        return int(row[0]), row[1], row[2], float(row[3]), row[4], row[5]

    def answer_rows(self, run: str | None = None) -> list[dict[str, Any]]:
        """Every answer with its query's facts (no segments), in the order given: for exports."""
        sql = (
            "SELECT q.id, q.run, q.task, q.priority, q.pair_key, q.created_at, q.status, a.label, a.annotator, "
            "a.created_at FROM preference_answers a JOIN preference_queries q ON q.id = a.query_id"
        )
        params: tuple = ()
        if run is not None:
            sql += " WHERE q.run = ?"
            params = (run,)
        with closing(self._connect()) as db:
            rows = db.execute(sql + " ORDER BY a.created_at, q.id", params).fetchall()
        out = []
        for query_id, run_name, task, priority, key, asked_at, status, label, annotator, answered_at in rows:
            seg0, _, seg1 = key.partition("|")
            out.append(
                {
                    "query_id": int(query_id),
                    "run": run_name,
                    "task": task,
                    "segment0": seg0,
                    "segment1": seg1,
                    "priority": float(priority),
                    "status": status,
                    "label": None if label is None else float(label),
                    "annotator": annotator,
                    "asked_at": float(asked_at),
                    "answered_at": float(answered_at),
                }
            )
        return out
