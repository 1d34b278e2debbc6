"""Running extracted skills in an env: one skill = H env steps of the frozen decoder.

The closed-loop decoder acts with the current state at every step (``a_t = tanh(decoder(s_t, z))``);
the open-loop decoder unrolls its action sequence from z alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

from sb3_skip.envs.kitchen import SUBTASK_QPOS_INDICES, SUBTASKS, subtasks_done
from sb3_skip.skills.checkpoint import SkillCheckpoint
from sb3_skip.skills.model import MixturePrior, OpenLoopDecoder


class NumpyMLP:
    """A frozen copy of an ``nn.Sequential`` of Linear / LayerNorm / LeakyReLU layers, run in numpy.

    For one state at a time, as in a skill env, torch's per-operator overhead costs about ten times
    the arithmetic (0.5 ms per decoder call against 0.05 ms here); the results match to float32
    precision.

    :param net: the network to copy (its parameters are copied now; later training is not seen)
    """

    def __init__(self, net: th.nn.Sequential):
        self.layers: list[tuple] = []
        for module in net:
            if isinstance(module, th.nn.Linear):
                self.layers.append(("linear", module.weight.detach().numpy().T.copy(), module.bias.detach().numpy().copy()))
            elif isinstance(module, th.nn.LayerNorm):
                self.layers.append(
                    ("norm", module.weight.detach().numpy().copy(), module.bias.detach().numpy().copy(), module.eps)
                )
            elif isinstance(module, th.nn.LeakyReLU) and 0 <= module.negative_slope < 1:
                self.layers.append(("leaky", np.float32(module.negative_slope)))
            else:
                raise TypeError(f"NumpyMLP cannot run a {type(module).__name__} layer.")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The network's output for one input vector (1-D, float32)."""
        for layer in self.layers:
            kind = layer[0]
            if kind == "linear":
                x = x @ layer[1] + layer[2]
            elif kind == "norm":
                centred = x - np.float32(float(x.sum()) / x.shape[0])
                inv_std = 1.0 / math.sqrt(float(centred @ centred) / centred.shape[0] + layer[3])
                x = centred * np.float32(inv_std) * layer[1] + layer[2]
            else:
                x = np.maximum(x, x * layer[1])  # LeakyReLU, slope < 1
        return x


class SkillDecoder:
    """Executes skills of a checkpoint: prior samples and decoded actions, numpy in, numpy out.

    :param checkpoint: a skill checkpoint (``kind == "skills"``)
    """

    def __init__(self, checkpoint: SkillCheckpoint):
        if checkpoint.config.kind != "skills":
            raise ValueError("This checkpoint holds a single-step behaviour prior, not skills.")
        self.checkpoint = checkpoint
        self.model = checkpoint.model.eval()
        self.horizon = checkpoint.config.horizon
        self.open_loop = isinstance(self.model.decoder, OpenLoopDecoder)
        self._planned: np.ndarray | None = None
        norm = checkpoint.normalizer
        self._mean = np.asarray(norm.mean, dtype=np.float32)
        self._std = np.asarray(norm.std, dtype=np.float32)
        self._clip = np.float32(norm.clip)
        self._net = None if self.open_loop else NumpyMLP(self.model.decoder.net)
        index = checkpoint.config.decoder_state
        self._state_index = None if index is None else np.asarray(index, dtype=np.int64)

    def _state(self, obs: np.ndarray) -> th.Tensor:
        return self.checkpoint.normalizer(th.as_tensor(obs, dtype=th.float32).reshape(1, -1))

    @th.no_grad()
    def sample_prior(
        self, obs: np.ndarray, rng: np.random.Generator, deterministic: bool = False, std_scale: float = 1.0
    ) -> np.ndarray:
        """A skill z ~ p(z | s) for one observation (the mean if ``deterministic``).

        A mixture prior first draws a component by its weight (``deterministic``: the heaviest one).

        ``std_scale`` multiplies the prior's std, as PriorSAC's ``prior_std_scale`` does for its warm-up.
        """
        prior = self.model.prior
        if isinstance(prior, MixturePrior):
            log_weight, means, log_stds = prior(self._state(obs))
            weight = log_weight[0].double().exp().numpy()
            k = int(weight.argmax()) if deterministic else int(rng.choice(len(weight), p=weight / weight.sum()))
            mean, log_std = means[:, k], log_stds[:, k]
        else:
            mean, log_std = prior(self._state(obs))
        if deterministic:
            return mean[0].numpy()
        noise = th.as_tensor(rng.standard_normal(mean.shape), dtype=th.float32)
        return (mean + std_scale * log_std.exp() * noise)[0].numpy()

    @th.no_grad()
    def start(self, z: np.ndarray) -> None:
        """Begin executing skill z (the open-loop decoder plans its H actions now)."""
        self._z = th.as_tensor(z, dtype=th.float32).reshape(1, -1)
        self._z_np = np.asarray(z, dtype=np.float32).reshape(-1)
        self._planned = th.tanh(self.model.decoder.rollout(self._z, self.horizon))[0].numpy() if self.open_loop else None

    def action(self, obs: np.ndarray, step: int) -> np.ndarray:
        """The action of the running skill at its ``step``-th env step."""
        if self._planned is not None:
            return self._planned[step]
        state = np.clip((np.asarray(obs, dtype=np.float32) - self._mean) / self._std, -self._clip, self._clip)
        if self._state_index is not None:
            state = state[self._state_index]
        return np.tanh(self._net(np.concatenate([state, self._z_np])))


@dataclass
class PriorRolloutResult:
    """What executing prior-sampled skills did in one episode.

    :param subtasks_completed: subtasks whose goal state was reached during the episode (any order)
    :param object_displacement: summed L2 change of each subtask's joints from the start state
    :param steps: env steps taken
    :param ordered_completed: leading subtasks of the env's task done at the end (its
        ``info["subtasks_completed"]``, what the task reward counts; 0 for an env without it)
    """

    subtasks_completed: list[str] = field(default_factory=list)
    object_displacement: float = 0.0
    steps: int = 0
    ordered_completed: int = 0


def rollout_prior_skills(
    env: gym.Env,
    decoder: SkillDecoder,
    seed: int,
    max_steps: int = 280,
    deterministic: bool = False,
    reset_options: dict[str, Any] | None = None,
    prior_std_scale: float = 1.0,
    first_skills: Sequence[np.ndarray] = (),
) -> PriorRolloutResult:
    """One episode of skills drawn from the learned prior, each executed for H steps (no RL).

    The episode ends after ``max_steps`` env steps, or earlier when the env terminates (its task is done).

    :param env: a kitchen task env (``env.unwrapped.data`` gives the simulator state)
    :param decoder: the skills
    :param seed: seeds the reset and the skill samples
    :param max_steps: episode length in env steps
    :param deterministic: use the prior's mean instead of samples
    :param reset_options: passed to ``env.reset``, e.g. ``{"qpos": ..., "qvel": ...}`` to start
        from a recorded state (subtasks already done there are not counted)
    :param prior_std_scale: the prior's std times this (PriorSAC's ``prior_std_scale``)
    :param first_skills: skills to execute first, in turn, before the prior's (e.g. a demonstration's
        first posterior skills: what a prior that chose that demonstration's mode would start with)
    """
    if not (math.isfinite(prior_std_scale) and prior_std_scale > 0):
        raise ValueError(f"prior_std_scale must be a finite number > 0, got {prior_std_scale!r}.")
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed, options=reset_options)
    data = env.unwrapped.data
    start = data.qpos.copy()
    done_at_start = set(subtasks_done(start))
    completed: list[str] = []
    steps, ordered, terminated, skills = 0, 0, False, 0
    while steps < max_steps and not terminated:
        if skills < len(first_skills):
            z = first_skills[skills]
        else:
            z = decoder.sample_prior(obs, rng, deterministic, prior_std_scale)
        decoder.start(z)
        skills += 1
        for k in range(decoder.horizon):
            obs, _, terminated, _, info = env.step(decoder.action(obs, k))
            steps += 1
            ordered = info.get("subtasks_completed", ordered)
            completed += [s for s in subtasks_done(data.qpos) if s not in done_at_start and s not in completed]
            if steps >= max_steps or terminated:
                break
    displacement = sum(
        float(np.linalg.norm(data.qpos[SUBTASK_QPOS_INDICES[s]] - start[SUBTASK_QPOS_INDICES[s]])) for s in SUBTASKS
    )
    return PriorRolloutResult(completed, displacement, steps, ordered)
