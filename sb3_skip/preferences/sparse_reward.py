"""SkiP's ablation with a learned sparse subtask-completion reward instead of preferences.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021, section 5, "How should we incorporate human
feedback during the skill execution phase?": the teacher gives binary feedback on whether a
(sub)task has been solved, a reward classifier is learned from it, and RL gets 1 for a high-level
transition ``(s_t, z, s_{t+H})`` that completes a subtask, 0 otherwise; both approaches use the
same number of queries. The loop is PEBBLE's (Lee, Smith, Abbeel, ICML 2021): query sessions, model
updates, relabelling of the whole replay buffer.

Everything but the learner and the queries is the preference machinery
(:class:`~sb3_skip.preferences.PreferenceCallback`, :class:`~sb3_skip.preferences.PreferenceRewardWrapper`):
the agent only ever gets the classifier's reward (the wrapper rewards each step with the newest
model file, the callback publishes every new model to all envs, SubprocVecEnv included, and
relabels every valid buffer row, the wrapped-around part included), and the run resumes from its
state file.

A query is one state of the recent-episode pool (the last 100 complete episodes): with probability
``end_share`` an episode's last state (where a task is completed, if anywhere, so positives exist),
else the state after a uniformly chosen skill. The scripted teacher answers with the true stage
there (leading subtasks completed, as the env recorded it); one label = one queried state, so
``label_budget`` means the same number of answers as with preferences. Every query and answer is
kept in the ``state_queries`` table of the run's preference store and in the state file.
"""

from __future__ import annotations

import io
import json
import os
import time
from collections.abc import Collection
from contextlib import closing
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_skip.preferences.callback import PreferenceCallback
from sb3_skip.preferences.reward_model import LearnedReward
from sb3_skip.preferences.reward_wrapper import PreferenceRewardWrapper
from sb3_skip.preferences.segments import Episode, SegmentBuffer
from sb3_skip.preferences.store import PreferenceStore
from sb3_skip.preferences.subtask_classifier import SubtaskClassifier, SubtaskLabels

#: Teachers of the sparse reward: the scripted one (``oracle`` is another name for it).
STAGE_TEACHERS: tuple[str, ...] = ("scripted", "oracle")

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


def sample_state_queries(
    buffer: SegmentBuffer,
    n: int,
    rng: np.random.Generator,
    end_share: float = 0.5,
    exclude: Collection[str] = (),
    tries: int = 10,
) -> list[StateQuery]:
    """Up to ``n`` distinct states of the buffer's episodes never asked before (module docstring).

    :param buffer: the recent complete episodes
    :param n: queries wanted
    :param rng: randomness of the draws
    :param end_share: probability of an episode's last state instead of a uniform post-skill state
    :param exclude: keys of the states asked before
    :param tries: redraws per query before giving up on it (few states left)
    """
    if not buffer.episodes:
        raise ValueError("The segment buffer holds no complete episode yet.")
    queries: list[StateQuery] = []
    seen = set(exclude)
    for _ in range(n * tries):
        if len(queries) == n:
            break
        episode = buffer.episodes[int(rng.integers(len(buffer.episodes)))]
        index = episode.length if rng.random() < end_share else int(rng.integers(1, episode.length + 1))
        query = StateQuery.from_episode(episode, index)
        if query.key not in seen:
            seen.add(query.key)
            queries.append(query)
    return queries


class ScriptedStageTeacher:
    """Answers a state query with the true number of leading subtasks completed there.

    :param name: annotator name
    """

    #: Answers come at once (the callback's late-answer machinery stays idle).
    asynchronous = False

    def __init__(self, name: str = "scripted"):
        self.name = name

    def answer(self, query: StateQuery) -> int:
        """The stage at the queried state."""
        return query.true_stage

    def collect(self) -> list:
        """No late answers."""
        return []

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Nothing to restore."""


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


class SparseRewardWrapper(PreferenceRewardWrapper):
    """Reward each skill step with the learned sparse reward; the true reward moves to ``info["true_reward"]``.

    :param env: a skill env (or any env with flat Box observations and actions)
    :param n_subtasks: the task's number of ordered subtasks; default the env's ``subtasks``
    :param kwargs: ``reward_model_path`` (the newest classifier, written by the callback), ``seed``
        (must match the callback's ``reward_seed``), ``n_members``, ``hidden``, ``n_layers`` and
        ``record_segments``, as :class:`~sb3_skip.preferences.PreferenceRewardWrapper`'s
    """

    def __init__(self, env: gym.Env, n_subtasks: int | None = None, **kwargs: Any):
        self.n_subtasks = int(n_subtasks) if n_subtasks is not None else len(env.get_wrapper_attr("subtasks"))
        super().__init__(env, **kwargs)

    def _build_model(self, obs_dim: int, skill_dim: int, **kwargs: Any) -> LearnedReward:
        return SubtaskClassifier(obs_dim, self.n_subtasks, **kwargs)


class SparseRewardCallback(PreferenceCallback):
    """Learn the sparse subtask-completion reward from a teacher's answers on single states (module docstring).

    Use it with :class:`SparseRewardWrapper` on the training env, with the same ``reward_model_path``,
    ``reward_seed``, network sizes and number of subtasks. Logs under ``sparse_reward/``.

    :param teacher: one of :data:`STAGE_TEACHERS`
    :param end_share: share of queries on an episode's last state
    :param state_dir: folder of the resumable state and of the default store (table ``state_queries``
        of ``preferences.db``) and classifier (``reward_model.pt``) paths
    :param kwargs: the schedule, pool, training, file, task and network arguments of
        :class:`~sb3_skip.preferences.PreferenceCallback` (``label_budget`` counts queried states,
        ``query_batch`` states per session; ``target_accuracy`` is the balanced stage accuracy), all
        but those of preference queries and late answers (:attr:`PREFERENCE_ONLY`)
    """

    log_prefix = "sparse_reward"
    wrapper_name = "sb3_skip.preferences.sparse_reward.SparseRewardWrapper"
    store_class = StateQueryStore
    #: PreferenceCallback arguments fixed here: states are drawn uniformly, the teacher answers at once.
    PREFERENCE_ONLY = (
        "sampling",
        "segment_length",
        "pool_factor",
        "teacher_kwargs",
        "answer_poll_every",
        "min_answers",
        "answer_wait_timeout",
        "answer_wait_poll",
    )

    def __init__(
        self, teacher: str = "scripted", end_share: float = 0.5, state_dir: str | os.PathLike = "sparse_reward", **kwargs: Any
    ):
        if teacher not in STAGE_TEACHERS:
            raise ValueError(f"Unknown sparse-reward teacher {teacher!r}; valid teachers are {list(STAGE_TEACHERS)}.")
        if not 0.0 <= end_share <= 1.0:
            raise ValueError(f"end_share must be in [0, 1], got {end_share}.")
        fixed = sorted(set(kwargs) & set(self.PREFERENCE_ONLY))
        if fixed:
            raise ValueError(f"SparseRewardCallback takes no {fixed} (preference queries only).")
        # Every episode with a transition is in the pool (segment_length 1); answers never come late.
        super().__init__(
            teacher=teacher, state_dir=state_dir, sampling="uniform", segment_length=1, answer_poll_every=None, **kwargs
        )
        self.end_share = float(end_share)

    def _build_learner(self) -> None:
        self.reward_model = SubtaskClassifier(self.obs_dim, len(self.subtasks), **self.model_kwargs, device="cpu")
        self.labels = SubtaskLabels(self.obs_dim, len(self.subtasks))

    def _build_teacher(self) -> ScriptedStageTeacher:
        return ScriptedStageTeacher(self.teacher_name)

    def _ask(self, n: int) -> tuple[int, int]:
        queries = sample_state_queries(self.buffer, n, self.rng, self.end_share, exclude=self.asked)
        for query in queries:
            self.asked.add(query.key)
            stage = self.teacher.answer(query)
            self.store.record_state(self.run_name, self.task, query, stage, self.teacher.name, meta={"session": self.sessions})
            self.labels.add(query.obs, stage)
        return len(queries), len(queries)

    def _settings(self) -> dict[str, Any]:
        return {**super()._settings(), "reward": "sparse", "end_share": self.end_share}

    def true_reward_correlation(self) -> dict[str, float]:
        """Diagnostics only: :meth:`PreferenceCallback.true_reward_correlation` and ``true_stage_accuracy``,
        the share of the recent episodes' states whose predicted stage is the recorded one."""
        out = super().true_reward_correlation()
        if len(self.buffer):
            obs = np.concatenate([e.boundary_obs for e in self.buffer.episodes])
            stages = np.concatenate([e.stages for e in self.buffer.episodes])
            out["true_stage_accuracy"] = float((self.reward_model.stages(obs) == stages).mean())
        return out
