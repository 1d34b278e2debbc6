"""The preference loop as an SB3 callback: query sessions, reward-model updates, replay-buffer relabelling.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021, Algorithm 1 (skill execution): every K steps
query the teacher on segment pairs, update the reward model, relabel the entire replay buffer;
Lee, Smith, Abbeel, "PEBBLE", ICML 2021 (session schedule, query selection, relabelling); Lee et
al., "B-Pref", NeurIPS 2021 D&B (simulated teachers).

Unlike the released SkiP / PEBBLE code, every valid row of the replay buffer is relabelled,
including the wrapped-around part of a full circular buffer, and no transition is ever stored with
the true reward (the :class:`~sb3_skip.preferences.PreferenceRewardWrapper` rewards each step with
the current model; the callback pushes every new model to all envs before relabelling).

Timing (SB3 off-policy algorithms): ``_on_step`` runs before the step's transition is stored, so
sessions run in ``_on_rollout_end``, after storing and before the gradient steps.

Schedule numbers count agent steps (``num_timesteps``: one per env per ``env.step``; for the skill
env one skill = H env steps). The callback keeps its own count, so a resumed run keeps its schedule.
Its state (labels, reward model with optimiser, counters, random generators, the teacher's state)
is written atomically to ``<state_dir>/state.pt`` after every session and at the end of training;
a callback started with an existing state file continues from it. The pool of recent episodes that
queries are drawn from is not saved: a resumed callback's first session waits until ``min_episodes``
new episodes are in. Every query and answer is also kept in the preference store
(``<state_dir>/preferences.db``).

A teacher that answers later (a person in the labelling app, ``sb3-skip label``) never holds training
up: its queries are posted to the store and training goes on with the current reward model. Its
answers are collected at every session and, between sessions, every ``answer_poll_every`` agent
steps; new answers trigger a reward-model update and relabelling at once. Only ``min_answers`` > 0
makes the trainer wait, once: at the first session, until that many answers (skips not counted) have
arrived, so the first reward model is trained on enough labels (``answer_wait_timeout`` seconds at
most).
"""

from __future__ import annotations

import os
import secrets
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback

from sb3_skip.common.atomic import atomic_torch_save, torch_load
from sb3_skip.envs.kitchen import TASKS
from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.feedback.segment import Episode
from sb3_skip.feedback.teacher import Teacher
from sb3_skip.preferences.exploration import bonus_scale
from sb3_skip.preferences.query import check_scheme, pair_identity, select_queries
from sb3_skip.preferences.replay import PreferenceReplayBuffer, as_preference_buffer
from sb3_skip.preferences.reward_model import PREDICT_CHUNK, LearnedReward, PreferenceLabels, RewardEnsemble, TrainResult
from sb3_skip.preferences.segments import EpisodeCollector, SegmentBuffer
from sb3_skip.preferences.semi_supervised import SemiSupervision, UnlabelledPairs
from sb3_skip.preferences.teachers import TEACHER_NAMES, make_teacher

#: Version of the state file layout.
STATE_FORMAT = 1


def _next_observations(replay_buffer: ReplayBuffer, start: int, stop: int) -> np.ndarray:
    """Rows ``[start, stop)`` of the next observations (the following row when memory is optimised)."""
    if replay_buffer.optimize_memory_usage:
        return replay_buffer.observations[(np.arange(start, stop) + 1) % replay_buffer.buffer_size]
    return replay_buffer.next_observations[start:stop]


def relabel_replay_buffer(
    replay_buffer: ReplayBuffer,
    reward_model: LearnedReward,
    action_space: spaces.Box,
    policy: Any = None,
    chunk_rows: int | None = None,
) -> int:
    """Overwrite the reward of every valid row of an SB3 replay buffer with the learned reward.

    Valid rows are ``[0, pos)`` or, once the circular buffer is full, all of them (the part written
    after wrapping around included). Rewards are ``(buffer_size, n_envs)``; the state, the skill and
    the next state of each transition are the stored observation, action and next observation (a
    squashing policy's actions are mapped back to the env's action box, as the env saw them, then
    clipped to it).

    :param replay_buffer: an SB3 ``ReplayBuffer`` with flat observations
    :param reward_model: the learned reward to label with (preference ensemble or subtask classifier)
    :param action_space: the env's action space
    :param policy: the algorithm's policy (to unscale squashed actions), or None
    :param chunk_rows: buffer rows per forward pass
    :return: number of transitions relabelled (rows x n_envs)
    """
    if not isinstance(replay_buffer, ReplayBuffer) or isinstance(replay_buffer.observations, dict):
        raise ValueError(f"Relabelling needs an SB3 ReplayBuffer with flat observations, got {type(replay_buffer).__name__}.")
    rows = replay_buffer.buffer_size if replay_buffer.full else replay_buffer.pos
    n_envs = replay_buffer.n_envs
    chunk_rows = chunk_rows or max(1, PREDICT_CHUNK // n_envs)
    for start in range(0, rows, chunk_rows):
        stop = min(rows, start + chunk_rows)
        obs = replay_buffer.observations[start:stop]
        actions = replay_buffer.actions[start:stop].reshape(stop - start, n_envs, -1)
        if policy is not None and getattr(policy, "squash_output", False):
            actions = policy.unscale_action(actions)
        actions = np.clip(actions, action_space.low, action_space.high)
        next_obs = _next_observations(replay_buffer, start, stop).reshape(stop - start, n_envs, -1)
        obs = obs.reshape(stop - start, n_envs, -1)
        if isinstance(replay_buffer, PreferenceReplayBuffer) and replay_buffer.track_bonus:
            rewards, replay_buffer.bonuses[start:stop] = reward_model.reward_and_disagreement(obs, actions)
        else:
            rewards = reward_model.transition_rewards(obs, actions, next_obs)
        replay_buffer.rewards[start:stop] = rewards
    return rows * n_envs


def _correlation(a: np.ndarray, b: np.ndarray) -> float | None:
    if len(a) < 2 or np.std(a) == 0 or np.std(b) == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


class PreferenceCallback(BaseCallback):
    """Learn the reward from a teacher's preferences while an off-policy agent trains (module docstring).

    Use it with :class:`~sb3_skip.preferences.PreferenceRewardWrapper` on the training env, with the
    same ``reward_model_path``, ``reward_seed`` and network sizes. A subclass learns another reward
    with the same sessions, publishing, relabelling and state by replacing :meth:`_build_learner`,
    :meth:`_build_teacher` and :meth:`_ask` (the sparse-reward ablation,
    :class:`~sb3_skip.preferences.SparseRewardCallback`).

    :param teacher: a name of :data:`~sb3_skip.preferences.teachers.TEACHER_NAMES`
    :param label_budget: total queries that may be asked (skipped ones count)
    :param query_batch: queries per session
    :param session_every: agent steps between sessions
    :param first_session: agent steps before the first session; default the model's ``learning_starts``
    :param sampling: ``uniform``, ``disagreement`` or ``entropy``
    :param segment_length: M, skill transitions per segment
    :param max_episodes: recent complete episodes the segments are drawn from
    :param pool_factor: candidate pairs per query for disagreement / entropy sampling
    :param max_epochs: reward-model epochs per session at most
    :param train_batch_size: label pairs per reward-model gradient step
    :param target_accuracy: stop training once the training accuracy exceeds it
    :param state_dir: folder of the resumable state and of the default store and model paths
    :param reward_model_path: file the envs load the model from; default ``<state_dir>/reward_model.pt``
    :param store_path: preference store; default ``<state_dir>/preferences.db``
    :param subtasks: the task's ordered subtasks or task code; default read from the env
    :param task: the task's name in the store (e.g. the env id); default the subtasks
    :param run_name: the run's name in the store; default the state folder's absolute path
    :param n_members: reward ensemble size
    :param hidden: reward network width
    :param n_layers: reward network hidden layers
    :param learning_rate: reward model learning rate
    :param reward_seed: seed of the initial reward model (as the wrapper's ``seed``)
    :param reward_offset: added to the ensemble mean in the RL reward and the relabelled buffer
        (as the wrapper's; :mod:`sb3_skip.preferences.reward_model` says why it is -1)
    :param seed: seed of the query draws, the teacher's noise and the reward model's shuffles
    :param min_episodes: complete episodes needed before a session can run (else it waits)
    :param teacher_kwargs: extra settings of a scripted teacher (e.g. ``{"eps_mistake": 0.2}``)
    :param answer_poll_every: with a teacher that answers later: agent steps between looks at the store
        for new answers between sessions (None: only at sessions)
    :param min_answers: with a teacher that answers later: wait at the first session until this many
        answers (decisive or equal; skips do not count) have arrived before the first reward update;
        0 never waits
    :param answer_wait_timeout: seconds that wait lasts at most (None: until the answers are there);
        training then goes on with whatever arrived
    :param answer_wait_poll: seconds between looks at the store while waiting
    :param pseudo_label_threshold: SURF's pseudo-labels (:mod:`sb3_skip.preferences.semi_supervised`):
        a member's least confidence for its label of an unlabelled pair to be trained on; None: none
    :param pseudo_label_weight: the pseudo-labelled loss's weight
    :param unlabelled_ratio: unlabelled pairs drawn into the pseudo-label pool per query asked
    :param unlabelled_batch_ratio: pooled pairs per labelled pair in a reward-model batch
    :param crop: SURF's temporal cropping: most skill transitions cut from a segment in training (0: none)
    :param exploration_bonus: RUNE's beta_0 (:mod:`sb3_skip.preferences.exploration`): the sampled rewards
        add this, decayed, times the ensemble's disagreement; 0: none (the training env's wrapper needs
        ``record_disagreement=True``)
    :param exploration_decay: RUNE's rho: beta_t = beta_0 (1 - rho)^t, t in agent steps
    :param hybrid_replay_share: QPA's hybrid experience replay (:mod:`sb3_skip.preferences.replay`): the
        share of each RL batch drawn from the most recent transitions; 0: none (QPA: 0.5, with a
        query pool of the last 10 episodes, ``max_episodes=10``, and uniform sampling)
    :param hybrid_replay_steps: how many of the most recent agent steps that share comes from
    :param verbose: 1 prints a line per session
    """

    #: Prefix of the logged keys.
    log_prefix = "preferences"
    #: The env wrapper the training env needs (named in errors).
    wrapper_name = "sb3_skip.preferences.PreferenceRewardWrapper"
    #: The store of queries and answers.
    store_class: type[PreferenceStore] = PreferenceStore

    def __init__(
        self,
        teacher: str = "scripted",
        label_budget: int = 1000,
        query_batch: int = 128,
        session_every: int = 3333,
        first_session: int | None = None,
        sampling: str = "disagreement",
        segment_length: int = 5,
        max_episodes: int = 100,
        pool_factor: int = 10,
        max_epochs: int = 200,
        train_batch_size: int = 128,
        target_accuracy: float = 0.97,
        state_dir: str | os.PathLike = "preferences",
        reward_model_path: str | os.PathLike | None = None,
        store_path: str | os.PathLike | None = None,
        subtasks: Sequence[str] | str | None = None,
        task: str | None = None,
        run_name: str | None = None,
        n_members: int = 3,
        hidden: int = 256,
        n_layers: int = 3,
        learning_rate: float = 3e-4,
        reward_seed: int = 0,
        reward_offset: float = -1.0,
        seed: int = 0,
        min_episodes: int = 2,
        teacher_kwargs: dict[str, Any] | None = None,
        answer_poll_every: int | None = 500,
        min_answers: int = 0,
        answer_wait_timeout: float | None = None,
        answer_wait_poll: float = 1.0,
        pseudo_label_threshold: float | None = None,
        pseudo_label_weight: float = 1.0,
        unlabelled_ratio: int = 10,
        unlabelled_batch_ratio: int = 1,
        crop: int = 0,
        exploration_bonus: float = 0.0,
        exploration_decay: float = 1e-4,
        hybrid_replay_share: float = 0.0,
        hybrid_replay_steps: int = 200,
        verbose: int = 0,
    ):
        super().__init__(verbose)
        if teacher not in TEACHER_NAMES:
            raise ValueError(f"Unknown teacher {teacher!r}; valid teachers are {list(TEACHER_NAMES)}.")
        check_scheme(sampling)
        for name, value in (
            ("label_budget", label_budget),
            ("query_batch", query_batch),
            ("session_every", session_every),
            ("segment_length", segment_length),
            ("max_episodes", max_episodes),
            ("pool_factor", pool_factor),
            ("max_epochs", max_epochs),
            ("train_batch_size", train_batch_size),
            ("min_episodes", min_episodes),
        ):
            if int(value) < 1:
                raise ValueError(f"{type(self).__name__} needs {name} >= 1, got {value}.")
        if first_session is not None and first_session < 0:
            raise ValueError(f"first_session must be >= 0, got {first_session}.")
        if answer_poll_every is not None and int(answer_poll_every) < 1:
            raise ValueError(f"answer_poll_every must be >= 1 or None, got {answer_poll_every}.")
        if int(min_answers) < 0:
            raise ValueError(f"min_answers must be >= 0, got {min_answers}.")
        if answer_wait_timeout is not None and answer_wait_timeout < 0:
            raise ValueError(f"answer_wait_timeout must be >= 0 or None, got {answer_wait_timeout}.")
        if not answer_wait_poll > 0:
            raise ValueError(f"answer_wait_poll must be > 0, got {answer_wait_poll}.")
        self.semi = SemiSupervision(
            pseudo_label_threshold, float(pseudo_label_weight), int(unlabelled_ratio), int(unlabelled_batch_ratio), int(crop)
        )
        self.semi.check_segment_length(int(segment_length))
        bonus_scale(exploration_bonus, exploration_decay, 0)  # a clear error for bad values now
        self.exploration_bonus, self.exploration_decay = float(exploration_bonus), float(exploration_decay)
        if not 0.0 <= hybrid_replay_share <= 1.0 or int(hybrid_replay_steps) < 1:
            raise ValueError(
                f"hybrid_replay_share must be in [0, 1] and hybrid_replay_steps >= 1, got {hybrid_replay_share} "
                f"and {hybrid_replay_steps}."
            )
        self.hybrid_replay_share, self.hybrid_replay_steps = float(hybrid_replay_share), int(hybrid_replay_steps)
        self.answer_poll_every = None if answer_poll_every is None else int(answer_poll_every)
        self.min_answers = int(min_answers)
        self.answer_wait_timeout = None if answer_wait_timeout is None else float(answer_wait_timeout)
        self.answer_wait_poll = float(answer_wait_poll)
        #: Agent steps of the next look for late answers between sessions (not saved: it restarts).
        self.next_poll_at: int | None = None
        #: Seconds spent waiting for ``min_answers`` (0 when it never waited).
        self.waited_s = 0.0
        self._wait_done = False
        self.teacher_name = teacher
        self.label_budget, self.query_batch, self.session_every = int(label_budget), int(query_batch), int(session_every)
        self.first_session = first_session
        self.sampling = sampling
        self.segment_length, self.max_episodes, self.pool_factor = int(segment_length), int(max_episodes), int(pool_factor)
        self.max_epochs, self.train_batch_size, self.target_accuracy = (
            int(max_epochs),
            int(train_batch_size),
            float(target_accuracy),
        )
        self.state_dir = Path(state_dir)
        self.reward_model_path = Path(reward_model_path) if reward_model_path else self.state_dir / "reward_model.pt"
        self.store_path = Path(store_path) if store_path else self.state_dir / "preferences.db"
        self.subtasks_arg, self.task, self.run_name = subtasks, task, run_name
        self.model_kwargs = {
            "n_members": int(n_members),
            "hidden": int(hidden),
            "n_layers": int(n_layers),
            "learning_rate": float(learning_rate),
            "seed": int(reward_seed),
        }
        self.reward_offset = float(reward_offset)
        self.seed, self.min_episodes = int(seed), int(min_episodes)
        self.teacher_kwargs = dict(teacher_kwargs or {})
        # Counters (saved in the state file).
        self.agent_steps = 0
        self.next_session_at: int | None = None
        self.sessions = 0
        self.queries_asked = 0
        self.episodes_seen = 0
        #: Identities of the pairs asked so far (never asked again).
        self.asked: set[str] = set()
        self.last_train: TrainResult | None = None
        self.resumed = False
        self._token = secrets.token_hex(4)  # makes episode ids unique across resumed processes

    @property
    def state_path(self) -> Path:
        """The resumable state file."""
        return self.state_dir / "state.pt"

    @property
    def labels_used(self) -> int:
        """Labels the reward model is trained on (decisive and equal answers)."""
        return len(self.labels)

    # ------------------------------------------------------------------ set-up

    def _init_callback(self) -> None:
        if getattr(self, "_initialised_for", None) is self.model:
            return  # another learn() call on the same model: keep the in-memory state
        self._initialised_for = self.model
        name = type(self).__name__
        obs_space, action_space = self.model.observation_space, self.model.action_space
        if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1:
            raise ValueError(f"{name} needs a flat Box observation space, got {obs_space}.")
        if not isinstance(action_space, spaces.Box) or len(action_space.shape) != 1:
            raise ValueError(f"{name} needs a flat Box action space, got {action_space}.")
        self.obs_dim, self.skill_dim = obs_space.shape[0], action_space.shape[0]
        subtasks = self.subtasks_arg
        if subtasks is None:
            try:
                subtasks = self.training_env.get_attr("subtasks", indices=[0])[0]
            except AttributeError:
                raise ValueError(f"{name} needs `subtasks` (the task's ordered subtasks or task code).") from None
        if isinstance(subtasks, str) and subtasks in TASKS:
            subtasks = TASKS[subtasks].subtasks
        self.subtasks = tuple(subtasks)
        self._build_learner()
        #: Pairs nobody is asked about, for SURF's pseudo-labels (filled only when they are on).
        self.unlabelled = UnlabelledPairs(self.obs_dim, self.skill_dim, self.segment_length)
        self.buffer = SegmentBuffer(self.segment_length, self.max_episodes)
        self.collector = EpisodeCollector(self.training_env.num_envs)
        self.rng = np.random.default_rng(self.seed)
        self.state_dir.mkdir(parents=True, exist_ok=True)
        self.store = self.store_class(self.store_path)
        self.task = self.task or ", ".join(self.subtasks)
        self.run_name = self.run_name or str(self.state_dir.resolve())
        self.teacher = self._build_teacher()
        # The labelling app shows the run's progress against its budget.
        self.store.set_run(self.run_name, self.task, self.label_budget)
        if self.state_path.is_file():
            self.load_state()
            self.resumed = True
            if self.verbose:
                print(f"{name}: resumed {self.labels_used} labels, {self.sessions} sessions from {self.state_path}")
        if self.next_session_at is None:
            learning_starts = int(getattr(self.model, "learning_starts", 0))
            self.next_session_at = self.first_session if self.first_session is not None else learning_starts

    def _build_learner(self) -> None:
        """The reward model and its training set (:attr:`reward_model`, :attr:`labels`)."""
        self.reward_model: LearnedReward = RewardEnsemble(
            self.obs_dim, self.skill_dim, **self.model_kwargs, device="cpu", reward_offset=self.reward_offset
        )
        self.labels = PreferenceLabels(self.obs_dim, self.skill_dim, self.segment_length)

    def _build_teacher(self) -> Teacher[Any, Any]:
        """The teacher that answers this callback's queries (a subclass asks another kind of query)."""
        return make_teacher(
            self.teacher_name,
            self.subtasks,
            seed=self.seed + 1,
            store=self.store,
            run=self.run_name,
            task=self.task,
            **self.teacher_kwargs,
        )

    def _record(self, key: str, value: Any) -> None:
        self.logger.record(f"{self.log_prefix}/{key}", value)

    def _on_training_start(self) -> None:
        buffer = getattr(self.model, "replay_buffer", None)
        if buffer is None:
            raise ValueError(f"{type(self).__name__} needs an off-policy algorithm with a replay buffer (SAC, TD3, TQC).")
        if self.exploration_bonus > 0 or self.hybrid_replay_share > 0:
            # RUNE: the buffer keeps each transition's disagreement and adds the decayed bonus when sampled;
            # QPA: it draws part of each batch from the newest transitions.
            self.model.replay_buffer = as_preference_buffer(
                buffer,
                track_bonus=self.exploration_bonus > 0,
                recent_share=self.hybrid_replay_share,
                recent_steps=self.hybrid_replay_steps,
            )
            self._set_bonus_scale()
        # All envs (and any transition already in the buffer, e.g. a loaded replay buffer) use this model.
        self.publish_reward_model()
        self.relabel()

    # ------------------------------------------------------------------ per step

    def _set_bonus_scale(self) -> None:
        if self.exploration_bonus > 0:
            self.model.replay_buffer.bonus_scale = bonus_scale(self.exploration_bonus, self.exploration_decay, self.agent_steps)

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        self.agent_steps += len(infos)
        self._set_bonus_scale()
        for index, (info, done) in enumerate(zip(infos, dones)):
            record = info.get("preference_step")
            if record is None:
                raise RuntimeError(
                    f"{type(self).__name__} found no info['preference_step']: wrap the training env in "
                    f"{self.wrapper_name} (record_segments=True)."
                )
            steps = self.collector.add(index, record, bool(done))
            if steps is not None:
                self.episodes_seen += 1
                self.buffer.add_episode(Episode.from_transitions(f"{self._token}-{self.episodes_seen}", steps))
        return True

    def _on_rollout_end(self) -> None:
        if self.session_due():
            self.run_session()
        elif self.poll_due():
            self.poll_answers()
        self._record("labels", self.labels_used)
        self._record("queries", self.queries_asked)
        if self.exploration_bonus > 0:
            self._record("exploration_bonus_scale", self.model.replay_buffer.bonus_scale)

    def _on_training_end(self) -> None:
        self.save_state()

    # ------------------------------------------------------------------ sessions

    def session_due(self) -> bool:
        """Whether a session should run now (its time has come and there is budget or answers to wait for)."""
        if self.next_session_at is None or self.agent_steps < self.next_session_at:
            return False
        return self.queries_asked < self.label_budget or self.teacher.asynchronous

    def poll_due(self) -> bool:
        """Whether to look for a late-answering teacher's new answers now (between sessions)."""
        if not self.teacher.asynchronous or self.answer_poll_every is None or self.sessions == 0:
            return False
        if self.next_poll_at is None:
            self.next_poll_at = self.agent_steps + self.answer_poll_every
        return self.agent_steps >= self.next_poll_at

    def _collect_late(self) -> int:
        new_labels = 0
        for late in self.teacher.collect():
            if late.label is not None:
                self._add_label(late.seg0, late.seg1, late.label)
                new_labels += 1
        return new_labels

    def _first_update_blocked(self) -> bool:
        return (
            self.teacher.asynchronous
            and not self._wait_done
            and self.reward_model.version == 0
            and self.labels_used < self.min_answers
        )

    def poll_answers(self) -> int:
        """Collect answers that arrived since the last look; train, push and relabel if there are any.

        :return: the number of new labels
        """
        self.next_poll_at = self.agent_steps + (self.answer_poll_every or 1)
        new_labels = self._collect_late()
        if new_labels and not self._first_update_blocked():
            self._update_reward_model()
            self._record("labels", self.labels_used)
            if self.verbose:
                print(
                    f"{type(self).__name__}: {new_labels} new answers at {self.agent_steps} steps, {self.labels_used} "
                    f"labels in all, accuracy {self.last_train.accuracy:.3f}"
                )
        if new_labels:
            self.save_state()
        return new_labels

    def wait_for_answers(self) -> int:
        """Block until ``min_answers`` labels have arrived or ``answer_wait_timeout`` passed.

        :return: the number of new labels collected while waiting
        """
        start, new_labels = time.monotonic(), 0
        if self.verbose and self._first_update_blocked():
            print(
                f"{type(self).__name__}: waiting for {self.min_answers} answers before the first reward update "
                f"({self.labels_used} so far)"
            )
        while self._first_update_blocked():
            if self.answer_wait_timeout is not None and time.monotonic() - start >= self.answer_wait_timeout:
                if self.verbose:
                    print(
                        f"{type(self).__name__}: stopped waiting after {self.answer_wait_timeout:.0f} s with "
                        f"{self.labels_used} of {self.min_answers} answers"
                    )
                break
            time.sleep(self.answer_wait_poll)
            new_labels += self._collect_late()
        self.waited_s += time.monotonic() - start
        return new_labels

    def _update_reward_model(self) -> None:
        self.last_train = self.reward_model.train(
            self.labels,
            self.max_epochs,
            self.train_batch_size,
            self.target_accuracy,
            rng=self.rng,
            **self._semi_supervision(),
        )
        self.reward_model.version += 1
        self.publish_reward_model()
        relabelled = self.relabel()
        self._record("reward_accuracy", self.last_train.accuracy)
        self._record("reward_epochs", self.last_train.epochs)
        self._record("reward_loss", self.last_train.loss)
        self._record("relabelled", relabelled)
        self._record("reward_model_version", self.reward_model.version)

    def _semi_supervision(self) -> dict[str, Any]:
        """The reward model's SURF arguments (none while neither addition is on)."""
        if not self.semi.active:
            return {}
        pool = self.unlabelled if self.semi.pseudo_labels and len(self.unlabelled) else None
        # Before the pool has a pair, cropping alone applies.
        semi = self.semi if pool is not None else replace(self.semi, threshold=None)
        return {"semi": semi, "unlabelled": pool}

    def run_session(self) -> bool:
        """Ask, train, push the model, relabel, log, save. Returns False when it had to wait for episodes."""
        budget_left = self.label_budget - self.queries_asked
        if budget_left > 0 and len(self.buffer) < self.min_episodes:
            return False  # try again at the next rollout end
        new_labels = self._collect_late()
        if budget_left > 0:
            asked, labelled = self._ask(min(self.query_batch, budget_left))
            self.queries_asked += asked
            new_labels += labelled
        self.sessions += 1
        while self.next_session_at <= self.agent_steps:
            self.next_session_at += self.session_every
        if self.min_answers and self._first_update_blocked():
            self.save_state()  # the posted queries and counters are on disk while it waits
            new_labels += self.wait_for_answers()
        self._wait_done = True  # it waits once at most; after a timeout it goes on with what arrived
        if new_labels and not self._first_update_blocked():
            self._update_reward_model()
        self.next_poll_at = self.agent_steps + self.answer_poll_every if self.answer_poll_every else None
        self._record("sessions", self.sessions)
        self._record("reward_model_version", self.reward_model.version)
        for key, value in self.true_reward_correlation().items():
            self._record(key, value)
        self.save_state()
        if self.verbose:
            accuracy = f", accuracy {self.last_train.accuracy:.3f}" if new_labels and self.last_train else ""
            print(
                f"{type(self).__name__}: session {self.sessions} at {self.agent_steps} steps: {new_labels} new labels, "
                f"{self.labels_used} in all, {self.queries_asked}/{self.label_budget} queries{accuracy}"
            )
        return True

    def _ask(self, n: int) -> tuple[int, int]:
        """Select up to ``n`` queries, ask the teacher, keep the answers; returns (queries asked, new labels)."""
        queries = select_queries(self.buffer, self.reward_model, n, self.sampling, self.rng, self.pool_factor, exclude=self.asked)
        new_labels = 0
        for query, label in zip(queries, self.teacher.answer_batch(queries)):
            self.asked.add(pair_identity(query.seg0, query.seg1))
            if not self.teacher.asynchronous:
                self.store.record(
                    self.run_name,
                    self.task,
                    query.seg0,
                    query.seg1,
                    label,
                    self.teacher.name,
                    priority=query.score,
                    meta={"session": self.sessions},
                )
            if label is not None:
                self._add_label(query.seg0, query.seg1, label)
                new_labels += 1
        if self.semi.pseudo_labels and queries:
            # SURF draws its unlabelled pairs uniformly, as many per query as unlabelled_ratio says.
            self.unlabelled.add_pairs(self.buffer.sample_pairs(len(queries) * self.semi.unlabelled_ratio, self.rng))
        return len(queries), new_labels

    def _add_label(self, seg0, seg1, label: float) -> None:
        self.labels.add(seg0.obs, seg0.skills, seg1.obs, seg1.skills, label)

    # ------------------------------------------------------------------ model distribution and relabelling

    def publish_reward_model(self) -> None:
        """Write the model for the envs (atomically) and make every training env load it now."""
        self.reward_model.save(self.reward_model_path, include_optimizer=False)
        try:
            versions = self.training_env.env_method("reload_reward_model", str(self.reward_model_path))
        except AttributeError:
            raise RuntimeError(f"The training env has no reload_reward_model: wrap it in {self.wrapper_name}.") from None
        if any(v != self.reward_model.version for v in versions):
            raise RuntimeError(f"Envs loaded reward model versions {versions}, expected {self.reward_model.version}.")

    def relabel(self) -> int:
        """Relabel every valid replay-buffer row with the current model; returns the transitions relabelled."""
        return relabel_replay_buffer(self.model.replay_buffer, self.reward_model, self.model.action_space, self.model.policy)

    def true_reward_correlation(self) -> dict[str, float]:
        """Diagnostics only: correlation of learned and true rewards over the recent episodes.

        ``true_reward_corr`` per skill transition, ``true_return_corr`` per episode return.
        """
        out: dict[str, float] = {}
        if not len(self.buffer):
            return out
        data = self.buffer.transitions()
        learned = self.reward_model.transition_rewards(data["obs"], data["skills"], data["next_obs"])
        corr = _correlation(learned, data["true_rewards"])
        if corr is not None:
            out["true_reward_corr"] = corr
        lengths = np.cumsum([0] + [e.length for e in self.buffer.episodes])
        learned_returns = np.add.reduceat(learned, lengths[:-1])
        true_returns = np.asarray([e.true_rewards.sum() for e in self.buffer.episodes])
        corr = _correlation(learned_returns, true_returns)
        if corr is not None:
            out["true_return_corr"] = corr
        return out

    # ------------------------------------------------------------------ state

    def _settings(self) -> dict[str, Any]:
        return {
            "teacher": self.teacher_name,
            "segment_length": self.segment_length,
            "obs_dim": self.obs_dim,
            "skill_dim": self.skill_dim,
            "subtasks": list(self.subtasks),
            **{k: v for k, v in self.model_kwargs.items() if k != "learning_rate"},
            "reward_offset": self.reward_offset,
            "semi_supervision": self.semi.to_dict(),
            "exploration": [self.exploration_bonus, self.exploration_decay],
            "hybrid_replay": [self.hybrid_replay_share, self.hybrid_replay_steps],
        }

    def save_state(self) -> None:
        """Write labels, reward model, counters and random states to :attr:`state_path` atomically."""
        state = {
            "format": STATE_FORMAT,
            "settings": self._settings(),
            "counters": {
                "agent_steps": self.agent_steps,
                "next_session_at": self.next_session_at,
                "sessions": self.sessions,
                "queries_asked": self.queries_asked,
                "episodes_seen": self.episodes_seen,
            },
            "labels": self.labels.state_dict(),
            "unlabelled": self.unlabelled.state_dict(),
            "asked": sorted(self.asked),
            "reward_model": self.reward_model.state_dict(include_optimizer=True),
            "rng": self.rng.bit_generator.state,
            "teacher": self.teacher.state_dict(),
        }
        atomic_torch_save(state, self.state_path)

    def load_state(self) -> None:
        """Continue from :attr:`state_path` (same labels, reward model, counters and random states)."""
        state = torch_load(self.state_path)
        if state.get("format") != STATE_FORMAT:
            raise ValueError(f"{self.state_path} has state format {state.get('format')}, expected {STATE_FORMAT}.")
        # A state saved before SURF's, RUNE's and QPA's settings existed trained without them.
        before = {"semi_supervision": SemiSupervision().to_dict(), "exploration": [0.0, 1e-4], "hybrid_replay": [0.0, 200]}
        saved, current = {**before, **state["settings"]}, self._settings()
        different = {k: (saved.get(k), v) for k, v in current.items() if saved.get(k) != v}
        if different:
            raise ValueError(
                f"{self.state_path} belongs to a run with other preference settings {different} (saved, now); "
                "use another state folder to start a new run."
            )
        counters = state["counters"]
        self.agent_steps = int(counters["agent_steps"])
        self.next_session_at = counters["next_session_at"]
        self.sessions = int(counters["sessions"])
        self.queries_asked = int(counters["queries_asked"])
        self.episodes_seen = int(counters["episodes_seen"])
        self.labels = type(self.labels).from_state_dict(state["labels"])
        if "unlabelled" in state:
            self.unlabelled = UnlabelledPairs.from_state_dict(state["unlabelled"])
        self.asked = set(state["asked"])
        self.reward_model.load_state_dict(state["reward_model"])
        self.rng.bit_generator.state = state["rng"]
        self.teacher.load_state_dict(state["teacher"])
