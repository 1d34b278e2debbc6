"""A durable store of trajectory labels (structured / noisy) for skill extraction, keyed by episode id.

Labels are human feedback: they live apart from the dataset, in SQLite (WAL journal, one
transaction per answer), so a simulated teacher, a person in the labelling app and the trainer
can share them and none is lost when a process dies.

Trajectories a person should label are *requested* (:meth:`TrajectoryLabelStore.request_many`):
each request keeps the episode's simulator states, so the labelling app can render it without the
dataset; a request is open until its episode has a label, and a labelled episode is not asked again.
"""

from __future__ import annotations

import io
import json
import sqlite3
import time
from collections.abc import Iterable
from contextlib import closing
from dataclasses import dataclass
from typing import Any

import numpy as np

from sb3_skip.feedback.database import SQLiteStore

#: The two trajectory labels and their numeric targets for the classifier.
LABELS: dict[str, int] = {"noisy": 0, "structured": 1}

_SCHEMA = """
CREATE TABLE IF NOT EXISTS trajectory_labels (
    episode_id TEXT PRIMARY KEY,
    label      TEXT NOT NULL CHECK (label IN ('structured', 'noisy')),
    annotator  TEXT NOT NULL,
    created_at REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS trajectory_requests (
    id         INTEGER PRIMARY KEY AUTOINCREMENT,
    episode_id TEXT NOT NULL UNIQUE,
    dataset    TEXT NOT NULL DEFAULT '',
    priority   REAL NOT NULL DEFAULT 0,
    states     BLOB NOT NULL,
    meta       TEXT NOT NULL DEFAULT '{}',
    created_at REAL NOT NULL
);
"""


class RequestNotFound(ValueError):
    """No trajectory request has this id."""


class AlreadyLabelled(ValueError):
    """The requested trajectory has a label already (it is not asked again)."""


@dataclass
class TrajectoryRequest:
    """A trajectory a person is asked to label.

    :param id: the request's id
    :param episode_id: the episode's id in its dataset
    :param dataset: where the episode comes from (a path or Minari id, for the record)
    :param priority: higher is shown first
    :param meta: extra facts (e.g. ``steps``)
    :param created_at: when it was requested
    :param label: its label once given, else None
    :param annotator: who gave the label
    :param qpos: simulator joint positions per step, ``(T + 1, nq)`` (only from :meth:`TrajectoryLabelStore.get_request`)
    :param qvel: simulator joint velocities per step, ``(T + 1, nv)``
    """

    id: int
    episode_id: str
    dataset: str
    priority: float
    meta: dict[str, Any]
    created_at: float
    label: str | None = None
    annotator: str | None = None
    qpos: np.ndarray | None = None
    qvel: np.ndarray | None = None


def _states_to_bytes(qpos: np.ndarray, qvel: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, qpos=np.asarray(qpos, dtype=np.float64), qvel=np.asarray(qvel, dtype=np.float64))
    return buffer.getvalue()


def _states_from_bytes(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    with np.load(io.BytesIO(data), allow_pickle=False) as f:
        return f["qpos"], f["qvel"]


class TrajectoryLabelStore(SQLiteStore):
    """Structured / noisy labels of offline trajectories, in an SQLite file.

    :param path: the database file (created with its folder if missing)
    """

    SCHEMA = _SCHEMA

    def get(self, episode_id: str) -> tuple[str, str, float] | None:
        """``(label, annotator, created_at)`` of one episode, or None when it has no label."""
        with closing(self._connect()) as db:
            row = db.execute(
                "SELECT label, annotator, created_at FROM trajectory_labels WHERE episode_id = ?", (str(episode_id),)
            ).fetchone()
        return None if row is None else (row[0], row[1], float(row[2]))

    def rows(self) -> list[dict[str, Any]]:
        """Every label with its annotator and time, oldest first (for exports)."""
        with closing(self._connect()) as db:
            rows = db.execute(
                "SELECT l.episode_id, l.label, l.annotator, l.created_at, r.id, r.dataset FROM trajectory_labels l "
                "LEFT JOIN trajectory_requests r ON r.episode_id = l.episode_id ORDER BY l.created_at, l.episode_id"
            ).fetchall()
        return [
            {
                "episode_id": e,
                "label": label,
                "annotator": a,
                "labelled_at": float(t),
                "request_id": None if r is None else int(r),
                "dataset": d or "",
            }
            for e, label, a, t, r, d in rows
        ]

    # ------------------------------------------------------------------ requests (a person labels them)

    def request_many(
        self,
        requests: Iterable[tuple[str, np.ndarray, np.ndarray]],
        dataset: str = "",
        priority: float = 0.0,
        meta: dict[str, Any] | None = None,
    ) -> list[int]:
        """Ask for labels of trajectories, in one transaction; an episode requested before keeps its request.

        :param requests: ``(episode_id, qpos (T + 1, nq), qvel (T + 1, nv))`` per trajectory
        :param dataset: where the episodes come from (recorded with each request)
        :param priority: higher is shown first
        :param meta: extra JSON-serialisable facts stored with every request
        :return: the request ids, in the order given
        """
        ids = []
        with closing(self._connect()) as db, db:
            for episode_id, qpos, qvel in requests:
                qpos, qvel = np.asarray(qpos), np.asarray(qvel)
                if qpos.ndim != 2 or qvel.ndim != 2 or len(qpos) != len(qvel) or len(qpos) < 1:
                    raise ValueError(
                        f"A trajectory request needs qpos (T + 1, nq) and qvel (T + 1, nv), got "
                        f"{qpos.shape} and {qvel.shape} for {episode_id}."
                    )
                row = db.execute("SELECT id FROM trajectory_requests WHERE episode_id = ?", (str(episode_id),)).fetchone()
                if row is not None:
                    ids.append(int(row[0]))
                    continue
                info = {"steps": int(len(qpos) - 1), **(meta or {})}
                cursor = db.execute(
                    "INSERT INTO trajectory_requests (episode_id, dataset, priority, states, meta, created_at) "
                    "VALUES (?, ?, ?, ?, ?, ?)",
                    (str(episode_id), str(dataset), float(priority), _states_to_bytes(qpos, qvel), json.dumps(info), time.time()),
                )
                ids.append(int(cursor.lastrowid))
        return ids

    _REQUEST = (
        "SELECT r.id, r.episode_id, r.dataset, r.priority, r.meta, r.created_at, l.label, l.annotator "
        "FROM trajectory_requests r LEFT JOIN trajectory_labels l ON l.episode_id = r.episode_id"
    )

    @staticmethod
    def _request(row: tuple) -> TrajectoryRequest:
        return TrajectoryRequest(int(row[0]), row[1], row[2], float(row[3]), json.loads(row[4]), float(row[5]), row[6], row[7])

    def open_requests(self, limit: int | None = None) -> list[TrajectoryRequest]:
        """Requests whose episode has no label yet, highest priority first (without states)."""
        sql = f"{self._REQUEST} WHERE l.label IS NULL ORDER BY r.priority DESC, r.id"
        if limit is not None:
            sql += f" LIMIT {int(limit)}"
        with closing(self._connect()) as db:
            return [self._request(r) for r in db.execute(sql)]

    def get_request(self, request_id: int, with_states: bool = True) -> TrajectoryRequest:
        """One request with (unless ``with_states`` is False) its simulator states and, once labelled, its label."""
        with closing(self._connect()) as db:
            row = db.execute(f"{self._REQUEST} WHERE r.id = ?", (int(request_id),)).fetchone()
            states = None
            if with_states:
                states = db.execute("SELECT states FROM trajectory_requests WHERE id = ?", (int(request_id),)).fetchone()
        if row is None:
            raise RequestNotFound(f"No trajectory request with id {request_id}.")
        request = self._request(row)
        if with_states:
            request.qpos, request.qvel = _states_from_bytes(states[0])
        return request

    def answer_request(self, request_id: int, label: str, annotator: str) -> str:
        """Label a requested trajectory (committed before returning).

        :param request_id: the request
        :param label: ``"structured"`` or ``"noisy"``
        :param annotator: who gave it
        :return: the episode id
        :raises RequestNotFound: for an unknown request
        :raises AlreadyLabelled: when the episode has a label already
        """
        if label not in LABELS:
            raise ValueError(f"A trajectory label must be one of {sorted(LABELS)}, got {label!r}.")
        with closing(self._connect()) as db, db:
            row = db.execute("SELECT episode_id FROM trajectory_requests WHERE id = ?", (int(request_id),)).fetchone()
            if row is None:
                raise RequestNotFound(f"No trajectory request with id {request_id}.")
            try:
                db.execute("INSERT INTO trajectory_labels VALUES (?, ?, ?, ?)", (row[0], label, annotator, time.time()))
            except sqlite3.IntegrityError:
                raise AlreadyLabelled(
                    f"Trajectory {row[0]} (request {request_id}) is labelled already; it is not asked again."
                ) from None
            return str(row[0])

    def request_counts(self) -> dict[str, int]:
        """``requested``, ``labelled`` (requests with a label) and ``open`` requests."""
        with closing(self._connect()) as db:
            requested, labelled = db.execute(
                "SELECT COUNT(*), COUNT(l.label) FROM trajectory_requests r "
                "LEFT JOIN trajectory_labels l ON l.episode_id = r.episode_id"
            ).fetchone()
        return {"requested": int(requested), "labelled": int(labelled), "open": int(requested - labelled)}

    def add(self, episode_id: str, label: str, annotator: str = "simulated") -> None:
        """Store (or replace) one label, committed before returning.

        :param episode_id: the episode's id in its dataset (``"kitchen-noisy-v0:17"``)
        :param label: ``"structured"`` or ``"noisy"``
        :param annotator: who gave it
        """
        self.add_many([(episode_id, label)], annotator=annotator)

    def add_many(self, labels: Iterable[tuple[str, str]], annotator: str = "simulated") -> None:
        """Store several labels in one transaction."""
        rows = []
        for episode_id, label in labels:
            if label not in LABELS:
                raise ValueError(f"A trajectory label must be one of {sorted(LABELS)}, got {label!r}.")
            rows.append((str(episode_id), label, annotator, time.time()))
        with closing(self._connect()) as db, db:
            db.executemany(
                "INSERT INTO trajectory_labels VALUES (?, ?, ?, ?) ON CONFLICT(episode_id) DO UPDATE SET "
                "label=excluded.label, annotator=excluded.annotator, created_at=excluded.created_at",
                rows,
            )

    def labels(self) -> dict[str, str]:
        """All labels, ``{episode_id: label}``."""
        with closing(self._connect()) as db:
            return dict(db.execute("SELECT episode_id, label FROM trajectory_labels ORDER BY episode_id"))

    def __len__(self) -> int:
        with closing(self._connect()) as db:
            return int(db.execute("SELECT COUNT(*) FROM trajectory_labels").fetchone()[0])
