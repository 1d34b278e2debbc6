"""A Gymnasium wrapper that makes an env act in a learned skill space.

Pertsch et al., "Accelerating RL with Learned Skill Priors" (SPiRL), CoRL 2020; Wang et al.,
"Skill Preferences" (SkiP), CoRL 2021: the agent picks a latent skill z, the frozen closed-loop
decoder turns it into H env steps ``a_t = tanh(decoder(s_t, z))`` with the current state at every
step, and the agent sees the summed reward and the state after the skill.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_skip.skills.checkpoint import SkillCheckpoint
from sb3_skip.skills.defaults import default_skills_path
from sb3_skip.skills.execution import SkillDecoder


def load_skills(skills: SkillCheckpoint | str | os.PathLike | None) -> SkillCheckpoint:
    """A skill checkpoint from an object, a path, or ``None`` for the embedded default."""
    if isinstance(skills, SkillCheckpoint):
        return skills
    return SkillCheckpoint.load(default_skills_path() if skills is None else skills)


class SkillEnv(gym.Wrapper):
    """Latent skill actions: one step of this env is one skill, H steps of the wrapped env.

    The action is a ``Box(-1, 1, (latent_dim,))``; it is multiplied by ``latent_scale`` to give z
    (by default the checkpoint's data-derived scale, so the box covers the skills seen in the data).
    The skill stops early when the inner episode ends; time limits stay those of the wrapped env.
    ``info["skill"]`` reports what happened inside: the atomic ``states`` (steps + 1, obs),
    ``actions``, ``rewards``, the number of ``steps`` and the subtasks completed (``completions``,
    from the inner envs' ``step_completions``), plus the latent ``z``.

    :param env: the env to act in (its spaces must match the checkpoint's)
    :param skills: a skill checkpoint, its path, or ``None`` for the embedded default
    :param latent_scale: scale of the skill box; a float or per-dimension array
    :param record_atomic: keep the atomic states and actions in ``info`` (needed for preferences
        over segments and for relabelling; costs a copy per step)
    """

    def __init__(
        self,
        env: gym.Env,
        skills: SkillCheckpoint | str | os.PathLike | None = None,
        latent_scale: float | np.ndarray | None = None,
        record_atomic: bool = True,
    ):
        super().__init__(env)
        self.skills = load_skills(skills)
        self.skills.check_compatible(env.observation_space, env.action_space)
        self.decoder = SkillDecoder(self.skills)
        self.horizon = self.skills.config.horizon
        latent_dim = self.skills.config.latent_dim
        if latent_scale is None:
            latent_scale = self.skills.latent_scale if self.skills.latent_scale is not None else 2.0
        self.latent_scale = np.broadcast_to(np.asarray(latent_scale, dtype=np.float32), (latent_dim,)).copy()
        self.record_atomic = record_atomic
        self.action_space = spaces.Box(-1.0, 1.0, shape=(latent_dim,), dtype=np.float32)
        self.observation_space = env.observation_space
        self._obs: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._obs = obs
        return obs, info

    def skill_to_latent(self, action: np.ndarray) -> np.ndarray:
        """The latent z of a skill action in [-1, 1]."""
        return np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0) * self.latent_scale

    def step(self, action: np.ndarray):
        if self._obs is None:
            raise RuntimeError("Call reset() before step().")
        z = self.skill_to_latent(action)
        self.decoder.start(z)
        obs = self._obs
        states, actions, rewards, completions = [obs], [], [], []
        terminated = truncated = False
        info: dict[str, Any] = {}
        for k in range(self.horizon):
            atomic = self.decoder.action(obs, k)
            obs, reward, terminated, truncated, info = self.env.step(atomic)
            rewards.append(float(reward))
            completions.extend(info.get("step_completions", ()))
            if self.record_atomic:
                states.append(obs)
                actions.append(atomic)
            if terminated or truncated:
                break
        self._obs = obs
        info = dict(info)
        skill_info: dict[str, Any] = {"z": z, "steps": len(rewards), "rewards": np.asarray(rewards), "completions": completions}
        if self.record_atomic:
            skill_info["states"] = np.asarray(states)
            skill_info["actions"] = np.asarray(actions, dtype=np.float32)
        info["skill"] = skill_info
        return obs, float(np.sum(rewards)), terminated, truncated, info
