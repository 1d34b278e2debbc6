"""H-step training windows over offline trajectories, and the state normalisation stored with skills."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch as th

from sb3_skip.envs.episode import EpisodeRecord


@dataclass
class StateNormalizer:
    """Per-dimension standardisation of states, clipped (stored in the skill checkpoint).

    :param mean: per-dimension mean
    :param std: per-dimension standard deviation, already floored
    :param clip: normalised values are clipped to [-clip, clip]
    """

    mean: np.ndarray
    std: np.ndarray
    clip: float = 10.0

    #: Floor on the std: static object coordinates have std ~0, and a tiny floor turns
    #: off-distribution states into huge inputs (docs/design.md section 4, skill model).
    STD_FLOOR = 0.05

    @classmethod
    def fit(cls, states: np.ndarray, weights: np.ndarray | None = None) -> StateNormalizer:
        """Statistics of a (N, obs_dim) array of states, optionally weighted per state.

        :param states: the states
        :param weights: (N,) non-negative weights (e.g. the classifier's score of each state's
            trajectory), so that noise the skill loss ignores does not widen the statistics
        """
        if weights is None:
            return cls(mean=states.mean(axis=0), std=np.maximum(states.std(axis=0), cls.STD_FLOOR))
        weights = np.asarray(weights, dtype=np.float64)
        if weights.shape != (len(states),) or np.any(weights < 0) or weights.sum() <= 0:
            raise ValueError(f"weights must be {len(states)} non-negative numbers with a positive sum.")
        mean = np.average(states, axis=0, weights=weights)
        var = np.average((states - mean) ** 2, axis=0, weights=weights)
        return cls(mean=mean, std=np.maximum(np.sqrt(var), cls.STD_FLOOR))

    def __call__(self, states: th.Tensor) -> th.Tensor:
        """Normalise a tensor of states (any leading shape)."""
        key = (states.dtype, states.device)
        cache = self.__dict__.setdefault("_tensors", {})
        if key not in cache:  # converted once: this runs at every step of a skill env
            cache[key] = (
                th.as_tensor(self.mean, dtype=states.dtype, device=states.device),
                th.as_tensor(self.std, dtype=states.dtype, device=states.device),
            )
        mean, std = cache[key]
        return th.clamp((states - mean) / std, -self.clip, self.clip)

    def state_dict(self) -> dict:
        return {"mean": np.asarray(self.mean, dtype=np.float64), "std": np.asarray(self.std, dtype=np.float64), "clip": self.clip}

    @classmethod
    def from_state_dict(cls, state: dict) -> StateNormalizer:
        return cls(mean=np.asarray(state["mean"]), std=np.asarray(state["std"]), clip=float(state["clip"]))


class WindowSampler:
    """Samples windows of H + 1 states and H actions: a trajectory uniformly, then a window inside it.

    All episodes are held as one float32 tensor so a batch is a single gather.

    :param episodes: the trajectories (each with at least ``horizon`` actions)
    :param horizon: H, the number of actions per window
    """

    def __init__(self, episodes: Sequence[EpisodeRecord], horizon: int):
        usable = [e for e in episodes if len(e) >= horizon]
        if not usable:
            raise ValueError(f"No trajectory has at least {horizon} actions: cannot build {horizon}-step windows.")
        self.horizon = horizon
        self.episode_ids = [getattr(e, "episode_id", str(i)) for i, e in enumerate(usable)]
        self.sources = [e.source for e in usable]
        lengths = np.array([len(e) for e in usable])
        # Episode k's observations start at obs_offsets[k]; it has lengths[k] + 1 of them.
        self.obs_offsets = np.concatenate([[0], np.cumsum(lengths + 1)[:-1]])
        self.act_offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        self.num_windows = lengths - horizon + 1
        self.observations = th.as_tensor(np.concatenate([e.observations for e in usable]), dtype=th.float32)
        self.actions = th.as_tensor(np.concatenate([e.actions for e in usable]), dtype=th.float32)
        self._steps = th.arange(horizon + 1)

    def __len__(self) -> int:
        return len(self.num_windows)

    def gather(self, episodes: np.ndarray, starts: np.ndarray) -> tuple[th.Tensor, th.Tensor]:
        """Windows at given (episode, start) pairs: states (B, H + 1, obs), actions (B, H, act)."""
        obs_index = th.as_tensor(self.obs_offsets[episodes] + starts)[:, None] + self._steps
        act_index = th.as_tensor(self.act_offsets[episodes] + starts)[:, None] + self._steps[:-1]
        return self.observations[obs_index], self.actions[act_index]

    def sample(
        self,
        batch_size: int,
        rng: np.random.Generator,
        episodes: np.ndarray | None = None,
        probabilities: np.ndarray | None = None,
    ):
        """A batch of random windows.

        :param batch_size: number of windows
        :param rng: random generator
        :param episodes: restrict to these episode indices (e.g. the labelled ones)
        :param probabilities: draw episodes with these probabilities (one per episode of the pool)
            instead of uniformly
        :return: states, actions and the episode index of each window
        """
        pool = np.arange(len(self)) if episodes is None else np.asarray(episodes)
        if probabilities is None:
            chosen = pool[rng.integers(len(pool), size=batch_size)]
        else:
            chosen = pool[rng.choice(len(pool), size=batch_size, p=probabilities)]
        starts = (rng.random(batch_size) * self.num_windows[chosen]).astype(np.int64)
        states, actions = self.gather(chosen, starts)
        return states, actions, chosen

    def per_state(self, values: np.ndarray) -> np.ndarray:
        """Broadcast one value per episode to every one of its states (aligned with ``observations``)."""
        lengths = self.num_windows + self.horizon - 1  # actions per episode
        return np.repeat(np.asarray(values), lengths + 1)

    def episode_windows(self, episode: int, stride: int = 1) -> tuple[th.Tensor, th.Tensor]:
        """Every ``stride``-th window of one episode."""
        starts = np.arange(0, self.num_windows[episode], stride)
        return self.gather(np.full(len(starts), episode), starts)
