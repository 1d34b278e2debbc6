"""The query pool: segments of M consecutive skill transitions drawn from the most recent complete episodes.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021: a query compares two state-skill segments of
M = 5 skill transitions (50 env steps); Lee et al., "PEBBLE", ICML 2021: the query pool is the
most recent complete episodes (100), a segment's start is uniform within its episode.

:class:`~sb3_skip.feedback.segment.Segment` and :class:`~sb3_skip.feedback.segment.Episode` (what a
segment holds) live in :mod:`sb3_skip.feedback.segment`, with the store that keeps them. Episodes
shorter than M skill transitions yield no segment.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from sb3_skip.feedback.segment import Episode, Segment

#: Kitchen observation layout (see kitchen-facts): robot qpos 0-8, robot qvel 9-17,
#: object qpos 18-38, object qvel 39-58.
_KITCHEN_QPOS = np.r_[0:9, 18:39]
_KITCHEN_QVEL = np.r_[9:18, 39:59]


def kitchen_sim_state_from_obs(states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The simulator's (qpos, qvel) (30 and 29 per row) read from 59-dim kitchen observations.

    The observation carries the full joint state (with the env's small observation noise), so the
    atomic observations of a segment are enough to render every one of its env steps.

    :param states: observations, shape ``(..., 59)``
    """
    states = np.asarray(states)
    if states.shape[-1] != 59:
        raise ValueError(f"Kitchen observations have 59 entries, got shape {states.shape}.")
    return states[..., _KITCHEN_QPOS], states[..., _KITCHEN_QVEL]


class EpisodeCollector:
    """Gathers the per-step records of several envs into complete episodes.

    :param n_envs: number of envs of the vectorised env
    """

    def __init__(self, n_envs: int):
        self.partial: list[list[dict[str, Any]]] = [[] for _ in range(n_envs)]

    def add(self, env_index: int, record: dict[str, Any], done: bool) -> list[dict[str, Any]] | None:
        """Add one step of env ``env_index``; returns the episode's records when it ended."""
        self.partial[env_index].append(record)
        if not done:
            return None
        episode, self.partial[env_index] = self.partial[env_index], []
        return episode


class SegmentBuffer:
    """The most recent complete episodes; random segments with a uniform start.

    :param segment_length: M, skill transitions per segment
    :param max_episodes: episodes kept (the oldest are dropped)
    """

    def __init__(self, segment_length: int = 5, max_episodes: int = 100):
        if segment_length < 1 or max_episodes < 1:
            raise ValueError(f"segment_length and max_episodes must be >= 1, got {segment_length} and {max_episodes}.")
        self.segment_length = int(segment_length)
        self.episodes: deque[Episode] = deque(maxlen=int(max_episodes))
        #: Episodes offered but too short for a segment.
        self.too_short = 0

    def add_episode(self, episode: Episode) -> bool:
        """Keep an episode if it has at least M transitions; returns whether it was kept."""
        if episode.length < self.segment_length:
            self.too_short += 1
            return False
        self.episodes.append(episode)
        return True

    def __len__(self) -> int:
        return len(self.episodes)

    @property
    def n_segments(self) -> int:
        """Number of distinct segments that can be drawn."""
        return sum(e.length - self.segment_length + 1 for e in self.episodes)

    def sample(self, n: int, rng: np.random.Generator) -> list[Segment]:
        """``n`` random segments: a uniform episode, then a uniform start within it."""
        if not self.episodes:
            raise ValueError("The segment buffer holds no complete episode yet.")
        out = []
        for _ in range(n):
            episode = self.episodes[int(rng.integers(len(self.episodes)))]
            start = int(rng.integers(episode.length - self.segment_length + 1))
            out.append(episode.segment(start, self.segment_length))
        return out

    def sample_pairs(self, n: int, rng: np.random.Generator) -> list[tuple[Segment, Segment]]:
        """``n`` pairs of two different segments (when more than one segment exists)."""
        pairs = []
        for _ in range(n):
            seg0, seg1 = self.sample(2, rng)
            for _ in range(10):
                if seg0.key != seg1.key or self.n_segments < 2:
                    break
                seg1 = self.sample(1, rng)[0]
            pairs.append((seg0, seg1))
        return pairs

    def transitions(self) -> dict[str, np.ndarray]:
        """Every kept transition: ``obs``, ``next_obs``, ``skills``, ``true_rewards`` (for diagnostics)."""
        if not self.episodes:
            empty = np.zeros((0, 0), np.float32)
            return {"obs": empty, "next_obs": empty, "skills": empty, "true_rewards": np.zeros(0)}
        return {
            "obs": np.concatenate([e.boundary_obs[:-1] for e in self.episodes]),
            "next_obs": np.concatenate([e.boundary_obs[1:] for e in self.episodes]),
            "skills": np.concatenate([e.skills for e in self.episodes]),
            "true_rewards": np.concatenate([e.true_rewards for e in self.episodes]),
        }
