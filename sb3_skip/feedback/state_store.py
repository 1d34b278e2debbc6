"""The sparse-reward ablation's store: each queried state and the stage a teacher answered there.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021, section 5: binary feedback on whether a
(sub)task is solved at a state. It is the preference store (:mod:`.preference_store`) with one table
more, ``state_queries``, so a run of the ablation keeps its answers in the same ``preferences.db``
and :meth:`StateQueryStore.counts` counts them with the preference queries.
"""

from __future__ import annotations

import io
import json
import time
from contextlib import closing
from dataclasses import dataclass
from typing import Any

import numpy as np

from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.feedback.segment import Episode

_STATE_SCHEMA = """
CREATE TABLE IF NOT EXISTS state_queries (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    created_at  REAL NOT NULL,
    run         TEXT NOT NULL,
    task        TEXT NOT NULL,
    state_key   TEXT NOT NULL,
    state       BLOB NOT NULL,
    stage       INTEGER CHECK (stage IS NULL OR stage >= 0),
    annotator   TEXT,
    answered_at REAL,
    meta        TEXT NOT NULL DEFAULT '{}',
    UNIQUE (run, state_key)
);
"""


@dataclass
class StateQuery:
    """One state to ask about: which subtasks are completed there?

    :param key: unique id, ``"<episode>#<index>"``
    :param episode: id of the episode it comes from
    :param index: its skill boundary in the episode (0: the reset state)
    :param obs: the state, ``(obs_dim,)``
    :param true_stage: leading subtasks completed there as the env recorded it (the scripted teacher's answer)
    :param qpos: simulator joint positions there, or None (to show it in a labelling app)
    :param qvel: simulator joint velocities there, or None
    """

    key: str
    episode: str
    index: int
    obs: np.ndarray
    true_stage: int
    qpos: np.ndarray | None = None
    qvel: np.ndarray | None = None

    @classmethod
    def from_episode(cls, episode: Episode, index: int) -> StateQuery:
        """The state at skill boundary ``index`` of ``episode``."""
        pick = lambda a: None if a is None else np.asarray(a[index])
        return cls(
            key=f"{episode.id}#{index}",
            episode=episode.id,
            index=int(index),
            obs=np.asarray(episode.boundary_obs[index], dtype=np.float32),
            true_stage=int(episode.stages[index]),
            qpos=pick(episode.qpos),
            qvel=pick(episode.qvel),
        )

    def to_bytes(self) -> bytes:
        """A compressed ``.npz`` of the state (for the store)."""
        arrays = {"obs": self.obs, **{k: v for k, v in (("qpos", self.qpos), ("qvel", self.qvel)) if v is not None}}
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        return buffer.getvalue()


class StateQueryStore(PreferenceStore):
    """The preference store with a ``state_queries`` table: each queried state and its answered stage.

    :param path: the database file (created with its folder if missing)
    """

    SCHEMA = PreferenceStore.SCHEMA + _STATE_SCHEMA

    def record_state(
        self, run: str, task: str, query: StateQuery, stage: int | None, annotator: str, meta: dict[str, Any] | None = None
    ) -> int:
        """Keep a state query and its answer (one transaction); a state asked before keeps its first answer.

        :return: the query id
        """
        info = {"true_stage": query.true_stage, **(meta or {})}
        with closing(self._connect()) as db, db:
            db.execute(
                "INSERT OR IGNORE INTO state_queries (created_at, run, task, state_key, state, stage, annotator, "
                "answered_at, meta) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    time.time(),
                    run,
                    task,
                    query.key,
                    query.to_bytes(),
                    None if stage is None else int(stage),
                    annotator,
                    None if stage is None else time.time(),
                    json.dumps(info),
                ),
            )
            return int(db.execute("SELECT id FROM state_queries WHERE run = ? AND state_key = ?", (run, query.key)).fetchone()[0])

    def counts(self, run: str | None = None) -> dict[str, int]:
        """Number of queries by status: preference queries plus state queries (answered or skipped)."""
        counts = super().counts(run)
        sql = "SELECT stage IS NULL, COUNT(*) FROM state_queries" + ("" if run is None else " WHERE run = ?")
        with closing(self._connect()) as db:
            found = dict(db.execute(sql + " GROUP BY stage IS NULL", () if run is None else (run,)).fetchall())
        counts["answered"] += int(found.get(0, 0))
        counts["skipped"] += int(found.get(1, 0))
        return counts

    def state_answers(self, run: str | None = None) -> list[dict[str, Any]]:
        """Every state query (of one run), oldest first: ``id, run, task, key, obs, stage, annotator, meta``."""
        sql = "SELECT id, run, task, state_key, state, stage, annotator, meta FROM state_queries"
        params: tuple = ()
        if run is not None:
            sql += " WHERE run = ?"
            params = (run,)
        with closing(self._connect()) as db:
            rows = db.execute(sql + " ORDER BY id", params).fetchall()
        out = []
        for query_id, run_name, task, key, blob, stage, annotator, meta in rows:
            with np.load(io.BytesIO(blob), allow_pickle=False) as f:
                obs = f["obs"]
            out.append(
                {
                    "id": int(query_id),
                    "run": run_name,
                    "task": task,
                    "key": key,
                    "obs": obs,
                    "stage": None if stage is None else int(stage),
                    "annotator": annotator,
                    "meta": json.loads(meta),
                }
            )
        return out
