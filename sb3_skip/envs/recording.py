"""Record a kitchen episode step by step into an :class:`~sb3_skip.envs.episode.EpisodeRecord`."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from sb3_skip.envs.episode import EpisodeRecord
from sb3_skip.envs.kitchen import ACTION_DIM, subtasks_done


class EpisodeRecorder:
    """Keeps the observations, actions, simulator states and newly completed subtasks of an episode.

    The reward of a step is the number of subtasks (any order) that became done in it; subtasks
    already done at the start do not count.

    :param first_obs: the observation after reset
    :param data: the kitchen's ``MjData``, read after every step
    """

    def __init__(self, first_obs: np.ndarray, data: mujoco.MjData):
        self.data = data
        self._done_at_start = set(subtasks_done(data.qpos))
        self.completed: list[str] = []
        self.observations, self.actions, self.rewards = [first_obs], [], []
        self.qpos, self.qvel = [data.qpos.copy()], [data.qvel.copy()]

    def add(self, action: np.ndarray, obs: np.ndarray) -> None:
        """Record one step: the action taken and the observation it led to."""
        new = [s for s in subtasks_done(self.data.qpos) if s not in self._done_at_start and s not in self.completed]
        self.completed.extend(new)
        self.observations.append(obs)
        self.actions.append(action)
        self.rewards.append(float(len(new)))
        self.qpos.append(self.data.qpos.copy())
        self.qvel.append(self.data.qvel.copy())

    def record(self, source: str, seed: int, subtasks_attempted: Sequence[str] = ()) -> EpisodeRecord:
        """The finished episode."""
        return EpisodeRecord(
            observations=np.asarray(self.observations),
            actions=np.asarray(self.actions, dtype=np.float32).reshape(-1, ACTION_DIM),
            rewards=np.asarray(self.rewards, dtype=np.float64),
            qpos=np.asarray(self.qpos),
            qvel=np.asarray(self.qvel),
            source=source,
            subtasks_attempted=list(subtasks_attempted),
            subtasks_completed=list(self.completed),
            seed=seed,
        )
