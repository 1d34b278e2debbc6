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
kept in the ``state_queries`` table of the run's preference store
(:class:`~sb3_skip.feedback.state_store.StateQueryStore`) and in the state file.
"""

from __future__ import annotations

import os
from collections.abc import Collection, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_skip.feedback.state_store import StateQuery, StateQueryStore
from sb3_skip.feedback.teacher import Teacher
from sb3_skip.preferences.callback import PreferenceCallback
from sb3_skip.preferences.reward_model import LearnedReward
from sb3_skip.preferences.reward_wrapper import PreferenceRewardWrapper
from sb3_skip.preferences.segments import SegmentBuffer
from sb3_skip.preferences.subtask_classifier import SubtaskClassifier, SubtaskLabels

#: Teachers of the sparse reward: the scripted one (``oracle`` is another name for it).
STAGE_TEACHERS: tuple[str, ...] = ("scripted", "oracle")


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


class ScriptedStageTeacher(Teacher[StateQuery, int]):
    """Answers a state query with the true number of leading subtasks completed there.

    Its answers come at once (the callback's late-answer machinery stays idle) and it keeps no state.

    :param name: annotator name
    """

    def __init__(self, name: str = "scripted"):
        self.name = name

    def answer(self, query: StateQuery) -> int:
        """The stage at the queried state."""
        return query.true_stage

    def answer_batch(self, queries: Sequence[StateQuery]) -> list[int]:
        """:meth:`answer` each query, in order."""
        return [self.answer(query) for query in queries]


class SparseRewardWrapper(PreferenceRewardWrapper):
    """Reward each skill step with the learned sparse reward; the true reward moves to ``info["true_reward"]``.

    :param env: a skill env (or any env with flat Box observations and actions)
    :param n_subtasks: the task's number of ordered subtasks; default the env's ``subtasks``
    :param kwargs: ``reward_model_path`` (the newest classifier, written by the callback), ``seed``
        (must match the callback's ``reward_seed``), ``n_members``, ``hidden``, ``n_layers`` and
        ``record_segments``, as :class:`~sb3_skip.preferences.PreferenceRewardWrapper`'s
    """

    def __init__(self, env: gym.Env, n_subtasks: int | None = None, **kwargs: Any):
        if "reward_offset" in kwargs:
            raise ValueError("SparseRewardWrapper takes no reward_offset: its reward is a completion count, 0 when idle.")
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
        "reward_offset",
        "answer_poll_every",
        "min_answers",
        "answer_wait_timeout",
        "answer_wait_poll",
        "pseudo_label_threshold",
        "pseudo_label_weight",
        "unlabelled_ratio",
        "unlabelled_batch_ratio",
        "crop",
        "exploration_bonus",
        "exploration_decay",
        "hybrid_replay_share",
        "hybrid_replay_steps",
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
        for query, stage in zip(queries, self.teacher.answer_batch(queries)):
            self.asked.add(query.key)
            self.store.record_state(self.run_name, self.task, query, stage, self.teacher.name, meta={"session": self.sessions})
            self.labels.add(query.obs, stage)
        return len(queries), len(queries)

    def _settings(self) -> dict[str, Any]:
        settings = {k: v for k, v in super()._settings().items() if k != "reward_offset"}  # not a preference reward
        return {**settings, "reward": "sparse", "end_share": self.end_share}

    def true_reward_correlation(self) -> dict[str, float]:
        """Diagnostics only: :meth:`PreferenceCallback.true_reward_correlation` and ``true_stage_accuracy``,
        the share of the recent episodes' states whose predicted stage is the recorded one."""
        out = super().true_reward_correlation()
        if len(self.buffer):
            obs = np.concatenate([e.boundary_obs for e in self.buffer.episodes])
            stages = np.concatenate([e.stages for e in self.buffer.episodes])
            out["true_stage_accuracy"] = float((self.reward_model.stages(obs) == stages).mean())
        return out
