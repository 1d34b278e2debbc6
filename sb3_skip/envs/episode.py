"""One recorded kitchen episode, as collection produces it and the dataset stores it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Where an episode came from: a scripted expert demonstration or uniform random actions.
SOURCES: tuple[str, ...] = ("expert", "random")


@dataclass
class EpisodeRecord:
    """A kitchen episode with what a simulated teacher needs to label it later.

    :param observations: flat 59-dim states, shape (T + 1, 59)
    :param actions: actions in [-1, 1], shape (T, 9)
    :param rewards: subtasks newly completed per step, any order, shape (T,)
    :param qpos: noise-free simulator joint positions, shape (T + 1, 30) (to restore or render states)
    :param qvel: simulator joint velocities, shape (T + 1, 29)
    :param source: ``"expert"`` or ``"random"``
    :param subtasks_attempted: the ordered subtasks an expert tried (empty for random episodes)
    :param subtasks_completed: subtasks that became done during the episode, in completion order
    :param seed: the seed that generated the episode
    """

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    source: str
    subtasks_attempted: list[str] = field(default_factory=list)
    subtasks_completed: list[str] = field(default_factory=list)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise ValueError(f"Episode source must be one of {SOURCES}, got {self.source!r}.")
        steps = len(self.actions)
        for name, array, rows in (
            ("observations", self.observations, steps + 1),
            ("rewards", self.rewards, steps),
            ("qpos", self.qpos, steps + 1),
            ("qvel", self.qvel, steps + 1),
        ):
            if len(array) != rows:
                raise ValueError(f"EpisodeRecord.{name} has {len(array)} rows, expected {rows} for {steps} actions.")

    def __len__(self) -> int:
        return len(self.actions)
