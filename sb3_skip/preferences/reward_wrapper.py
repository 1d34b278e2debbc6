"""The learned reward r(s, z) in place of the env's reward, from the first step on.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021 (RL on the reward learned from preferences over
skills); Lee, Smith, Abbeel, "PEBBLE", ICML 2021 (the reward model's mean as the RL reward); Lee et
al., "B-Pref", NeurIPS 2021 D&B (simulated teachers need the true reward, the agent must not see it).

The wrapper sits on the skill env, or directly on the atomic kitchen env for the Atomic Preferences
(PEBBLE) baseline, where "skill" below reads "atomic action": r(s, a), one transition per env step,
and a segment's simulator states (one per env step) are all a labelling app needs. Each skill step
is rewarded with the reward model's ensemble mean of r(s, z) for the state BEFORE the skill and the
skill (the action, clipped to the action box), plus ``reward_offset`` (-1 by default, so that
terminating at success pays: :mod:`sb3_skip.preferences.reward_model`), so a transition is stored
in the replay buffer with the learned reward and no true reward ever reaches the agent; before any
label the model is the randomly initialised one (the same weights in every process, from
``seed``). The env's own reward goes to ``info["true_reward"]``
(evaluation and simulated teachers only), and ``info["preference_step"]`` holds what a query
segment needs (see :class:`~sb3_skip.feedback.segment.Episode`).

Keeping the model current across processes (SubprocVecEnv): the preference callback writes each new
model atomically to ``reward_model_path`` and calls ``env_method("reload_reward_model", path)``,
which returns every env's model version so the callback can check that all of them switched; on
every reset the wrapper also compares the file's identity (inode, mtime, size) with the one it
loaded and reloads it when it changed, which keeps envs the callback does not drive (the
evaluation env) on the newest model too.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_skip.common.atomic import torch_load
from sb3_skip.preferences.exploration import DISAGREEMENT_KEY
from sb3_skip.preferences.reward_model import LearnedReward, RewardEnsemble


class PreferenceRewardWrapper(gym.Wrapper):
    """Replace the reward with the learned r(s, z); the true reward moves to ``info["true_reward"]``.

    :param env: a skill env, the atomic kitchen env, or any env with flat Box observations and actions
    :param reward_model_path: file the newest reward model is written to (by the preference
        callback); read when present, else the seeded random initial model is used
    :param seed: seed of the initial model (must match the callback's ``reward_seed``)
    :param n_members: ensemble size
    :param hidden: hidden width
    :param n_layers: hidden layers
    :param record_segments: put ``info["preference_step"]`` (segment data) in every step's info
    :param reward_offset: added to the ensemble mean (must match the callback's ``reward_offset``)
    :param record_disagreement: put the ensemble's disagreement about each transition's reward in
        ``info["reward_disagreement"]`` (RUNE's exploration bonus: :mod:`sb3_skip.preferences.exploration`)
    """

    def __init__(
        self,
        env: gym.Env,
        reward_model_path: str | os.PathLike | None = None,
        seed: int = 0,
        n_members: int = 3,
        hidden: int = 256,
        n_layers: int = 3,
        record_segments: bool = True,
        reward_offset: float = -1.0,
        record_disagreement: bool = False,
    ):
        super().__init__(env)
        self.record_disagreement = bool(record_disagreement)
        self.reward_offset = float(reward_offset)
        obs_space, action_space = env.observation_space, env.action_space
        if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1:
            raise ValueError(f"PreferenceRewardWrapper needs a flat Box observation space, got {obs_space}.")
        if not isinstance(action_space, spaces.Box) or len(action_space.shape) != 1:
            raise ValueError(
                f"PreferenceRewardWrapper needs a flat Box action space (skills or atomic actions), got {action_space}."
            )
        self.reward_model = self._build_model(
            obs_space.shape[0], action_space.shape[0], n_members=n_members, hidden=hidden, n_layers=n_layers, seed=seed
        )
        self.reward_model_path = None if reward_model_path is None else Path(reward_model_path)
        self.record_segments = record_segments
        self._file_id: tuple[int, int, int] | None = None
        self._obs: np.ndarray | None = None
        self._stage = 0
        self._maybe_reload()

    # ------------------------------------------------------------------ the model

    def _build_model(self, obs_dim: int, skill_dim: int, **kwargs: Any) -> LearnedReward:
        """The initial learned reward (a subclass rewards with another model, e.g. the sparse ablation's)."""
        return RewardEnsemble(obs_dim, skill_dim, reward_offset=self.reward_offset, **kwargs)

    @property
    def reward_model_version(self) -> int:
        """Version of the reward model in use (0: the initial one)."""
        return self.reward_model.version

    @staticmethod
    def _identity(path: Path) -> tuple[int, int, int] | None:
        try:
            stat = path.stat()
        except FileNotFoundError:
            return None
        return (stat.st_ino, stat.st_mtime_ns, stat.st_size)

    def reload_reward_model(self, path: str | os.PathLike | None = None) -> int:
        """Load the reward model file (``path`` becomes the file watched from now on).

        :return: the loaded model's version
        """
        if path is not None:
            self.reward_model_path = Path(path)
        if self.reward_model_path is None:
            raise ValueError("No reward model file to load: pass a path.")
        identity = self._identity(self.reward_model_path)
        if identity is None:
            raise FileNotFoundError(f"No reward model at {self.reward_model_path}.")
        self.reward_model.load_state_dict(torch_load(self.reward_model_path))
        self._file_id = identity
        return self.reward_model.version

    def _maybe_reload(self) -> None:
        if self.reward_model_path is None:
            return
        identity = self._identity(self.reward_model_path)
        if identity is not None and identity != self._file_id:
            self.reload_reward_model()

    def _sim_state(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        data = getattr(self.env.unwrapped, "data", None)
        if data is None or not hasattr(data, "qpos"):
            return None, None
        return np.array(data.qpos, dtype=np.float64), np.array(data.qvel, dtype=np.float64)

    # ------------------------------------------------------------------ gym API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._maybe_reload()
        obs, info = self.env.reset(seed=seed, options=options)
        self._obs = np.asarray(obs)
        self._stage = int(info.get("subtasks_completed", 0))
        return obs, info

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("Call reset() before step().")
        box = self.action_space
        skill = np.clip(np.asarray(action, dtype=np.float32), box.low, box.high)
        obs_before, stage_before = self._obs, self._stage
        qpos_before, qvel_before = self._sim_state() if self.record_segments else (None, None)
        obs, true_reward, terminated, truncated, info = self.env.step(action)
        info = dict(info)
        if self.record_disagreement:
            reward, disagreement = self.reward_model.reward_and_disagreement(obs_before, skill)
            reward, info[DISAGREEMENT_KEY] = float(reward), float(disagreement)
        else:
            reward = float(self.reward_model.transition_rewards(obs_before, skill, np.asarray(obs)))
        info["true_reward"] = float(true_reward)
        stage_after = int(info.get("subtasks_completed", stage_before))
        if self.record_segments:
            qpos_after, qvel_after = self._sim_state()
            skill_info = info.get("skill") or {}
            info["preference_step"] = {
                "obs": obs_before,
                "next_obs": np.asarray(obs),
                "skill": skill,
                "true_reward": float(true_reward),
                "stage_before": stage_before,
                "stage_after": stage_after,
                "states": skill_info.get("states"),
                "qpos_before": qpos_before,
                "qvel_before": qvel_before,
                "qpos_after": qpos_after,
                "qvel_after": qvel_after,
                "reward_model_version": self.reward_model.version,
            }
        self._obs, self._stage = np.asarray(obs), stage_after
        return obs, reward, terminated, truncated, info
