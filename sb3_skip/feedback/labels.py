"""A durable store of trajectory labels (structured / noisy) for skill extraction, keyed by episode id.

Labels are human feedback: they live apart from the dataset, in SQLite (WAL journal, one
transaction per answer), so a simulated teacher, a person in the labelling app and the trainer
can share them and none is lost when a process dies.
"""

from __future__ import annotations

import os
import sqlite3
import time
from contextlib import closing
from pathlib import Path
from typing import Iterable

#: The two trajectory labels and their numeric targets for the classifier.
LABELS: dict[str, int] = {"noisy": 0, "structured": 1}

_SCHEMA = """
CREATE TABLE IF NOT EXISTS trajectory_labels (
    episode_id TEXT PRIMARY KEY,
    label      TEXT NOT NULL CHECK (label IN ('structured', 'noisy')),
    annotator  TEXT NOT NULL,
    created_at REAL NOT NULL
);
"""


class TrajectoryLabelStore:
    """Structured / noisy labels of offline trajectories, in an SQLite file.

    :param path: the database file (created with its folder if missing)
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with closing(self._connect()) as db, db:
            db.execute("PRAGMA journal_mode=WAL")
            db.executescript(_SCHEMA)

    def _connect(self) -> sqlite3.Connection:
        db = sqlite3.connect(self.path, timeout=30)
        db.execute("PRAGMA synchronous=FULL")
        return db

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
