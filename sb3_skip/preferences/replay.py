"""The replay buffer of the label-efficient additions: RUNE's exploration bonus and QPA's hybrid replay.

- **RUNE** (Liang et al., ICLR 2022; :mod:`sb3_skip.preferences.exploration`): each transition's
  ensemble disagreement is kept beside its learned reward (:attr:`PreferenceReplayBuffer.bonuses`,
  relabelled with the rewards) and ``bonus_scale`` times it is added to every sampled reward.
- **QPA's hybrid experience replay** (Hu et al., "Query-Policy Misalignment in Preference-Based
  Reinforcement Learning", ICLR 2024; huxiao09/QPA, ``agent/sac.py`` ``update_onpolicy_sample`` and
  ``replay_buffer.py`` ``sample_onpolicy``): a share of every batch (QPA's ``her_ratio``, 0.5) is drawn
  from the most recent transitions (QPA: the last 10 episodes), the rest uniformly, so the critic is
  most accurate where the current policy goes, which is also where QPA's queries come from (a small
  query pool of recent episodes: ``max_episodes``).

The preference callback puts this buffer in place of the algorithm's SB3 ``ReplayBuffer`` when
training starts and either addition is on, with the same settings and content.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

from sb3_skip.preferences.exploration import DISAGREEMENT_KEY


class PreferenceReplayBuffer(ReplayBuffer):
    """An SB3 replay buffer with RUNE's bonus column and QPA's hybrid sampling (module docstring).

    Takes :class:`~stable_baselines3.common.buffers.ReplayBuffer`'s arguments and:

    :param track_bonus: keep each transition's disagreement from its step's ``info["reward_disagreement"]``
        (:class:`~sb3_skip.preferences.PreferenceRewardWrapper` with ``record_disagreement=True``)
    :param recent_share: share of each sampled batch drawn from the most recent transitions (0: uniform)
    :param recent_steps: how many of the most recent rows that share is drawn from
    """

    def __init__(self, *args: Any, track_bonus: bool = False, recent_share: float = 0.0, recent_steps: int = 200, **kwargs: Any):
        super().__init__(*args, **kwargs)
        if not 0.0 <= recent_share <= 1.0:
            raise ValueError(f"recent_share must be in [0, 1], got {recent_share}.")
        if int(recent_steps) < 1:
            raise ValueError(f"recent_steps must be >= 1, got {recent_steps}.")
        if self.optimize_memory_usage and recent_share > 0:
            raise ValueError("Hybrid replay needs optimize_memory_usage=False (the next observation of the newest row).")
        self.track_bonus, self.recent_share, self.recent_steps = bool(track_bonus), float(recent_share), int(recent_steps)
        self.bonuses = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        #: RUNE's ``beta_t``: what the sampled rewards add per unit of disagreement (set by the callback).
        self.bonus_scale = 0.0

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        if self.track_bonus:
            try:
                self.bonuses[self.pos] = np.array([info[DISAGREEMENT_KEY] for info in infos], dtype=np.float32)
            except KeyError:
                raise ValueError(
                    f"{type(self).__name__} found no info[{DISAGREEMENT_KEY!r}]: wrap the training env in "
                    "PreferenceRewardWrapper(record_disagreement=True) (preferences.yml's exploration_bonus sets both)."
                ) from None
        super().add(obs, next_obs, action, reward, done, infos)

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> ReplayBufferSamples:
        if not self.recent_share:
            return super().sample(batch_size, env)
        rows = self.buffer_size if self.full else self.pos
        recent = int(round(self.recent_share * batch_size))
        back = np.random.randint(0, min(self.recent_steps, rows), size=recent)
        batch_inds = np.concatenate(
            [(self.pos - 1 - back) % self.buffer_size, np.random.randint(0, rows, size=batch_size - recent)]
        )
        return self._get_samples(batch_inds, env)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        # ReplayBuffer._get_samples draws the env index inside; draw it here to add the same rows' bonus.
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        if self.optimize_memory_usage:
            next_obs = self.observations[(batch_inds + 1) % self.buffer_size, env_indices, :]
        else:
            next_obs = self.next_observations[batch_inds, env_indices, :]
        rewards = self.rewards[batch_inds, env_indices]
        if self.bonus_scale:
            rewards = rewards + self.bonus_scale * self.bonuses[batch_inds, env_indices]
        data = (
            self._normalize_obs(self.observations[batch_inds, env_indices, :], env),
            self.actions[batch_inds, env_indices, :],
            self._normalize_obs(next_obs, env),
            (self.dones[batch_inds, env_indices] * (1 - self.timeouts[batch_inds, env_indices])).reshape(-1, 1),
            self._normalize_reward(rewards.reshape(-1, 1), env),
        )
        return ReplayBufferSamples(*tuple(map(self.to_torch, data)))


def as_preference_buffer(buffer: ReplayBuffer, **settings: Any) -> PreferenceReplayBuffer:
    """``buffer`` as a :class:`PreferenceReplayBuffer` with the same settings and content, and ``settings``
    (its bonuses 0 until relabelled); one that already is one gets the settings."""
    if isinstance(buffer, PreferenceReplayBuffer):
        for key, value in settings.items():
            setattr(buffer, key, value)
        return buffer
    if type(buffer) is not ReplayBuffer:
        raise ValueError(f"RUNE's bonus and QPA's hybrid replay need SB3's ReplayBuffer, got {type(buffer).__name__}.")
    new = PreferenceReplayBuffer(
        buffer.buffer_size * buffer.n_envs,  # the constructor divides the size among the envs
        buffer.observation_space,
        buffer.action_space,
        device=buffer.device,
        n_envs=buffer.n_envs,
        optimize_memory_usage=buffer.optimize_memory_usage,
        handle_timeout_termination=buffer.handle_timeout_termination,
        **settings,
    )
    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts", "pos", "full"):
        if hasattr(buffer, name):
            setattr(new, name, getattr(buffer, name))
    return new
