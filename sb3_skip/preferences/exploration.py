"""RUNE's exploration bonus: the reward ensemble's disagreement, decayed, added to the learned reward.

Liang, Shu, Lee, Abbeel, "Reward Uncertainty for Exploration in Preference-based Reinforcement
Learning" (RUNE), ICLR 2022 (rll-research/rune, ``agent/sac_explore.py``): the critic's target uses
``r_hat + beta_t * r_int``, where ``r_hat`` is the ensemble's mean reward of a transition, ``r_int``
the standard deviation over its members, both stored and relabelled with the reward model, and
``beta_t = beta_0 (1 - rho)^t`` decays with the agent's steps (RUNE: beta_0 0.05, rho 1e-5 per env
step; one skill step is 10 env steps, so 1e-4 here keeps its horizon).

:class:`DisagreementBonusReplayBuffer` keeps ``r_int`` beside the learned reward and adds
``beta_t * r_int`` to the rewards it samples, with the ``beta_t`` of the moment (set by the
preference callback every step), so relabelling and the decay never rewrite each other's numbers.
The preference callback puts it in place of the algorithm's replay buffer when training starts
(``exploration_bonus`` > 0), so any off-policy SB3 algorithm gets the bonus without a setting of its own.

The bonus interacts with PriorSAC's divergence term: both reward the agent for leaving what it knows
(the prior's skills, the reward model's certainty), and the bonus is >= 0, so with a large ``beta_0``
a transition's reward can rise above 0 and the offset's promise (terminating at success pays,
:mod:`sb3_skip.preferences.reward_model`) no longer holds early in training: keep ``beta_0`` small
against the reward's scale (members' tanh outputs, their std at most 1).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

#: The info key the reward wrapper puts a transition's ensemble disagreement under.
DISAGREEMENT_KEY = "reward_disagreement"


def bonus_scale(initial: float, decay: float, agent_steps: int) -> float:
    """RUNE's ``beta_t = beta_0 (1 - rho)^t``."""
    if not initial >= 0 or not 0 <= decay < 1:
        raise ValueError(f"The exploration bonus needs beta_0 >= 0 and 0 <= decay < 1, got {initial} and {decay}.")
    return float(initial * (1.0 - decay) ** agent_steps)


def with_disagreement_bonus(buffer: ReplayBuffer) -> DisagreementBonusReplayBuffer:
    """``buffer`` as a :class:`DisagreementBonusReplayBuffer` with the same settings and content
    (its bonuses 0 until relabelled); a buffer that already is one is returned as it is."""
    if isinstance(buffer, DisagreementBonusReplayBuffer):
        return buffer
    if type(buffer) is not ReplayBuffer:
        raise ValueError(f"RUNE's exploration bonus needs SB3's ReplayBuffer, got {type(buffer).__name__}.")
    new = DisagreementBonusReplayBuffer(
        buffer.buffer_size * buffer.n_envs,  # the constructor divides the size among the envs
        buffer.observation_space,
        buffer.action_space,
        device=buffer.device,
        n_envs=buffer.n_envs,
        optimize_memory_usage=buffer.optimize_memory_usage,
        handle_timeout_termination=buffer.handle_timeout_termination,
    )
    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts", "pos", "full"):
        if hasattr(buffer, name):
            setattr(new, name, getattr(buffer, name))
    return new


class DisagreementBonusReplayBuffer(ReplayBuffer):
    """A replay buffer whose sampled rewards are the learned reward plus ``bonus_scale`` times the
    ensemble's disagreement (RUNE; module docstring).

    Takes :class:`~stable_baselines3.common.buffers.ReplayBuffer`'s arguments. Each transition's
    disagreement comes from its step's ``info["reward_disagreement"]``
    (:class:`~sb3_skip.preferences.PreferenceRewardWrapper` with ``record_disagreement=True``);
    :attr:`bonuses` is relabelled with the rewards.
    """

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.bonuses = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        #: ``beta_t``: what the sampled rewards add per unit of disagreement (0 until the callback sets it).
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
        try:
            self.bonuses[self.pos] = np.array([info[DISAGREEMENT_KEY] for info in infos], dtype=np.float32)
        except KeyError:
            raise ValueError(
                f"{type(self).__name__} found no info[{DISAGREEMENT_KEY!r}]: wrap the training env in "
                "PreferenceRewardWrapper(record_disagreement=True) (preferences.yml's exploration_bonus sets both)."
            ) from None
        super().add(obs, next_obs, action, reward, done, infos)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        # ReplayBuffer._get_samples draws the env index inside; draw it here to add the same rows' bonus.
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        if self.optimize_memory_usage:
            next_obs = self.observations[(batch_inds + 1) % self.buffer_size, env_indices, :]
        else:
            next_obs = self.next_observations[batch_inds, env_indices, :]
        rewards = self.rewards[batch_inds, env_indices] + self.bonus_scale * self.bonuses[batch_inds, env_indices]
        data = (
            self._normalize_obs(self.observations[batch_inds, env_indices, :], env),
            self.actions[batch_inds, env_indices, :],
            self._normalize_obs(next_obs, env),
            (self.dones[batch_inds, env_indices] * (1 - self.timeouts[batch_inds, env_indices])).reshape(-1, 1),
            self._normalize_reward(rewards.reshape(-1, 1), env),
        )
        return ReplayBufferSamples(*tuple(map(self.to_torch, data)))
