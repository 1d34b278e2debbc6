"""Behaviour-cloning pre-training of a SAC actor on a dataset's expert actions (PEBBLE baseline).

Wang et al., "Skill Preferences" (SkiP), CoRL 2021, baselines: *Atomic Preferences*, based on
PEBBLE (Lee, Smith, Abbeel, ICML 2021), "pretrains the SAC agent with behavior cloning over the
optimal offline dataset" before learning from preferences over atomic segments.

SB3's SAC actor acts with ``a = tanh(u)``, ``u ~ N(mean(s), exp(log_std(s)))``; its deterministic
action is ``tanh(mean(s))``. Pre-training fits ``tanh(mean(s))`` to the expert action (mapped to
the policy's [-1, 1] box) by mean squared error, and pulls ``log_std(s)`` toward a fixed target
(default -2: a pre-tanh std of 0.14, narrow around the expert yet still exploring), with its own
Adam optimiser so SAC's optimiser state is untouched. The critic is not pre-trained.

:class:`BehaviourCloningCallback` runs it once, when training starts (before any env step), so a
zoo config can ask for it; a model that has already trained (``num_timesteps > 0``, e.g. a run
continued with ``-i``) is left as it is.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback


def _check_actor(policy: Any) -> None:
    if not hasattr(getattr(policy, "actor", None), "get_action_dist_params"):
        raise ValueError(
            f"Behaviour-cloning pre-training needs a SAC-style squashed Gaussian actor, got {type(policy).__name__}."
        )


def deterministic_action_mse(policy: Any, observations: np.ndarray, actions: np.ndarray, batch: int = 4096) -> float:
    """Mean squared error between the policy's deterministic actions and ``actions`` (env units)."""
    _check_actor(policy)
    observations = np.asarray(observations, dtype=np.float32)
    target = policy.scale_action(np.asarray(actions, dtype=np.float32))
    errors = []
    with th.no_grad():
        for start in range(0, len(observations), batch):
            obs = th.as_tensor(observations[start : start + batch], device=policy.device)
            mean, _, _ = policy.actor.get_action_dist_params(obs)
            errors.append(((th.tanh(mean).cpu().numpy() - target[start : start + batch]) ** 2).sum())
    return float(np.sum(errors) / max(1, target.size))


def pretrain_actor(
    policy: Any,
    observations: np.ndarray,
    actions: np.ndarray,
    gradient_steps: int,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    target_log_std: float = -2.0,
    seed: int = 0,
) -> dict[str, float]:
    """Fit a SAC actor's squashed mean to expert actions and its log-std to a target (module docstring).

    :param policy: an SB3 SAC policy (or any with a squashed-Gaussian ``actor`` and ``scale_action``)
    :param observations: states ``(N, obs_dim)``
    :param actions: the expert's actions in them, in the env's action box ``(N, action_dim)``
    :param gradient_steps: Adam steps
    :param batch_size: transitions per step
    :param learning_rate: Adam learning rate
    :param target_log_std: the pre-tanh log-std the actor is pulled toward
    :param seed: seed of the batch draws
    :return: ``mse_before`` and ``mse_after`` (deterministic action vs expert, in [-1, 1] units), ``log_std``
        (the actor's mean log-std afterwards)
    """
    _check_actor(policy)
    observations = np.asarray(observations, dtype=np.float32)
    actions = np.asarray(actions, dtype=np.float32)
    if observations.ndim != 2 or actions.ndim != 2 or len(observations) != len(actions) or not len(actions):
        raise ValueError(
            f"Behaviour cloning needs matching non-empty (N, obs_dim) states and (N, action_dim) actions, "
            f"got {observations.shape} and {actions.shape}."
        )
    if gradient_steps < 0 or batch_size < 1:
        raise ValueError(f"gradient_steps must be >= 0 and batch_size >= 1, got {gradient_steps} and {batch_size}.")
    before = deterministic_action_mse(policy, observations, actions)
    obs_all = th.as_tensor(observations, device=policy.device)
    # Targets a little inside the box: tanh never reaches +-1.
    target_all = th.as_tensor(np.clip(policy.scale_action(actions), -0.999, 0.999), device=policy.device)
    actor = policy.actor
    optimizer = th.optim.Adam(actor.parameters(), lr=learning_rate)
    generator = th.Generator().manual_seed(seed)
    actor.set_training_mode(True)
    log_std = th.zeros(1)
    for _ in range(gradient_steps):
        index = th.randint(len(obs_all), (min(batch_size, len(obs_all)),), generator=generator).to(policy.device)
        mean, log_std, _ = actor.get_action_dist_params(obs_all[index])
        loss = ((th.tanh(mean) - target_all[index]) ** 2).mean() + ((log_std - target_log_std) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    actor.set_training_mode(False)
    return {
        "mse_before": before,
        "mse_after": deterministic_action_mse(policy, observations, actions),
        "log_std": float(log_std.detach().mean()),
    }


class BehaviourCloningCallback(BaseCallback):
    """Pre-train the actor on a dataset's expert transitions when training starts (module docstring).

    :param dataset: dataset folder or Minari id (``sb3-skip collect``); None: no pre-training
    :param gradient_steps: Adam steps (0: no pre-training)
    :param batch_size: transitions per step
    :param learning_rate: Adam learning rate
    :param target_log_std: the pre-tanh log-std the actor is pulled toward
    :param source: the episodes cloned (``expert``)
    :param seed: seed of the batch draws
    :param verbose: 1 prints a line before and after
    """

    def __init__(
        self,
        dataset: str | os.PathLike | None = None,
        gradient_steps: int = 10_000,
        batch_size: int = 256,
        learning_rate: float = 1e-3,
        target_log_std: float = -2.0,
        source: str = "expert",
        seed: int = 0,
        verbose: int = 1,
    ):
        super().__init__(verbose)
        if int(gradient_steps) < 0:
            raise ValueError(f"gradient_steps must be >= 0, got {gradient_steps}.")
        self.dataset = None if dataset is None else str(dataset)
        self.gradient_steps, self.batch_size = int(gradient_steps), int(batch_size)
        self.learning_rate, self.target_log_std = float(learning_rate), float(target_log_std)
        self.source, self.seed = source, int(seed)
        #: What :func:`pretrain_actor` returned (None until it ran).
        self.result: dict[str, float] | None = None

    def _on_training_start(self) -> None:
        if self.dataset is None or self.gradient_steps == 0:
            if self.verbose:
                print("BehaviourCloningCallback: no dataset or no steps, the actor is not pre-trained")
            return
        if self.model.num_timesteps > 0:
            return  # a model that has trained already keeps its actor
        from sb3_skip.data.dataset import load_offline_dataset

        observations, actions = load_offline_dataset(self.dataset).transitions(self.source)
        if not len(actions):
            raise ValueError(f"{self.dataset} has no {self.source} episodes to clone.")
        if self.verbose:
            print(f"BehaviourCloningCallback: {self.gradient_steps} steps on {len(actions)} {self.source} transitions")
        self.result = pretrain_actor(
            self.model.policy,
            observations,
            actions,
            self.gradient_steps,
            self.batch_size,
            self.learning_rate,
            self.target_log_std,
            self.seed,
        )
        for key, value in self.result.items():
            self.logger.record(f"bc/{key}", value)
        if self.verbose:
            print(f"BehaviourCloningCallback: action MSE {self.result['mse_before']:.4f} -> {self.result['mse_after']:.4f}")

    def _on_step(self) -> bool:
        return True
