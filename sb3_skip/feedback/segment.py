"""What a preference query shows: a segment of M skill transitions, and the episode it is cut from.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021: a query compares two state-skill segments of
M = 5 skill transitions (50 env steps).

A segment holds what the reward model needs (the state before each skill and the skill), what a
simulated teacher needs (true rewards, the first and last states, the ordered subtasks completed at
each skill boundary) and what a labelling app needs to show it (the atomic observations and, when
the env is a MuJoCo env, the simulator state at each skill boundary). The preference store keeps
segments serialised (:meth:`Segment.to_bytes`), so they live here, below the stores, with
:class:`Episode` (the sparse-reward ablation's state queries are states of an episode).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class Segment:
    """M consecutive skill transitions of one episode.

    :param key: unique id, ``"<episode>@<start>"``
    :param episode: id of the episode it comes from
    :param start: index of its first skill transition in the episode
    :param obs: state before each skill, ``(M, obs_dim)``
    :param skills: the skills (skill env actions), ``(M, skill_dim)``
    :param true_rewards: the env's reward of each skill transition, ``(M,)`` (teacher and diagnostics only)
    :param last_obs: the state after the last skill, ``(obs_dim,)``
    :param stages: ordered subtasks of the task completed at each skill boundary, ``(M + 1,)``
    :param states: the atomic observations from the first to the last state, or None
    :param qpos: simulator joint positions at each skill boundary ``(M + 1, nq)``, or None
    :param qvel: simulator joint velocities at each skill boundary ``(M + 1, nv)``, or None
    """

    key: str
    episode: str
    start: int
    obs: np.ndarray
    skills: np.ndarray
    true_rewards: np.ndarray
    last_obs: np.ndarray
    stages: np.ndarray
    states: np.ndarray | None = None
    qpos: np.ndarray | None = None
    qvel: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.obs = np.asarray(self.obs, dtype=np.float32)
        self.skills = np.asarray(self.skills, dtype=np.float32)
        self.true_rewards = np.asarray(self.true_rewards, dtype=np.float64)
        self.last_obs = np.asarray(self.last_obs, dtype=np.float32)
        self.stages = np.asarray(self.stages, dtype=np.int64)
        m = len(self.obs)
        if self.obs.ndim != 2 or self.skills.ndim != 2 or len(self.skills) != m or self.true_rewards.shape != (m,):
            raise ValueError(
                f"A segment needs obs (M, obs_dim), skills (M, skill_dim) and true_rewards (M,), got "
                f"{self.obs.shape}, {self.skills.shape} and {self.true_rewards.shape}."
            )
        if self.last_obs.shape != self.obs.shape[1:]:
            raise ValueError(f"last_obs must have shape {self.obs.shape[1:]}, got {self.last_obs.shape}.")
        if self.stages.shape != (m + 1,):
            raise ValueError(f"stages must have shape ({m + 1},), one per skill boundary, got {self.stages.shape}.")

    @property
    def length(self) -> int:
        """M, the number of skill transitions."""
        return len(self.obs)

    @property
    def first_obs(self) -> np.ndarray:
        """The state at the segment's start."""
        return self.obs[0]

    @property
    def boundary_obs(self) -> np.ndarray:
        """The states at the M + 1 skill boundaries (first ... last)."""
        return np.concatenate([self.obs, self.last_obs[None]], axis=0)

    @property
    def true_return(self) -> float:
        """Sum of the true rewards."""
        return float(self.true_rewards.sum())

    @property
    def last_stage(self) -> int:
        """Ordered subtasks completed at the last state."""
        return int(self.stages[-1])

    # ------------------------------------------------------------------ serialisation

    def to_bytes(self) -> bytes:
        """A compressed ``.npz`` of the segment (for the preference store)."""
        arrays: dict[str, np.ndarray] = {
            "key": np.asarray(self.key),
            "episode": np.asarray(self.episode),
            "start": np.asarray(self.start),
            "obs": self.obs,
            "skills": self.skills,
            "true_rewards": self.true_rewards,
            "last_obs": self.last_obs,
            "stages": self.stages,
        }
        for name in ("states", "qpos", "qvel"):
            value = getattr(self, name)
            if value is not None:
                arrays[name] = np.asarray(value)
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        return buffer.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> Segment:
        """Inverse of :meth:`to_bytes`."""
        with np.load(io.BytesIO(data), allow_pickle=False) as f:
            return cls(
                key=str(f["key"]),
                episode=str(f["episode"]),
                start=int(f["start"]),
                obs=f["obs"],
                skills=f["skills"],
                true_rewards=f["true_rewards"],
                last_obs=f["last_obs"],
                stages=f["stages"],
                **{name: f[name] for name in ("states", "qpos", "qvel") if name in f.files},
            )


@dataclass
class Episode:
    """One complete episode in skill steps (T transitions).

    :param id: unique id
    :param boundary_obs: states at the T + 1 skill boundaries
    :param skills: ``(T, skill_dim)``
    :param true_rewards: ``(T,)``
    :param stages: ordered subtasks completed at each boundary, ``(T + 1,)``
    :param atomic_states: per transition, the atomic observations from its first to its last state, or None
    :param qpos: simulator qpos at each boundary ``(T + 1, nq)``, or None
    :param qvel: simulator qvel at each boundary ``(T + 1, nv)``, or None
    """

    id: str
    boundary_obs: np.ndarray
    skills: np.ndarray
    true_rewards: np.ndarray
    stages: np.ndarray
    atomic_states: list[np.ndarray] | None = None
    qpos: np.ndarray | None = None
    qvel: np.ndarray | None = None

    @property
    def length(self) -> int:
        return len(self.skills)

    @classmethod
    def from_transitions(cls, episode_id: str, transitions: Sequence[dict[str, Any]]) -> Episode:
        """Build an episode from the per-step records of :class:`~sb3_skip.preferences.PreferenceRewardWrapper`."""
        if not transitions:
            raise ValueError("An episode needs at least one transition.")
        obs = [np.asarray(t["obs"], dtype=np.float32) for t in transitions]
        obs.append(np.asarray(transitions[-1]["next_obs"], dtype=np.float32))
        stages = [int(t.get("stage_before", 0)) for t in transitions] + [int(transitions[-1].get("stage_after", 0))]
        atomic = None
        if all(t.get("states") is not None for t in transitions):
            atomic = [np.asarray(t["states"], dtype=np.float32) for t in transitions]
        qpos = qvel = None
        if all(t.get("qpos_before") is not None for t in transitions) and transitions[-1].get("qpos_after") is not None:
            qpos = np.stack([t["qpos_before"] for t in transitions] + [transitions[-1]["qpos_after"]])
            qvel = np.stack([t["qvel_before"] for t in transitions] + [transitions[-1]["qvel_after"]])
        return cls(
            id=episode_id,
            boundary_obs=np.stack(obs),
            skills=np.stack([np.asarray(t["skill"], dtype=np.float32) for t in transitions]),
            true_rewards=np.asarray([float(t["true_reward"]) for t in transitions]),
            stages=np.asarray(stages, dtype=np.int64),
            atomic_states=atomic,
            qpos=qpos,
            qvel=qvel,
        )

    def segment(self, start: int, length: int) -> Segment:
        """The segment of ``length`` transitions from ``start``."""
        if not 0 <= start <= self.length - length:
            raise ValueError(f"A segment of {length} from {start} does not fit an episode of {self.length} transitions.")
        stop = start + length
        states = None
        if self.atomic_states is not None:
            pieces = [s[:-1] for s in self.atomic_states[start:stop]] + [self.atomic_states[stop - 1][-1:]]
            states = np.concatenate(pieces, axis=0)
        return Segment(
            key=f"{self.id}@{start}",
            episode=self.id,
            start=start,
            obs=self.boundary_obs[start:stop],
            skills=self.skills[start:stop],
            true_rewards=self.true_rewards[start:stop],
            last_obs=self.boundary_obs[stop],
            stages=self.stages[start : stop + 1],
            states=states,
            qpos=None if self.qpos is None else self.qpos[start : stop + 1],
            qvel=None if self.qvel is None else self.qvel[start : stop + 1],
        )
