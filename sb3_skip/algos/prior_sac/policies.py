"""Policies of prior-regularised SAC: an actor shaped like the learned prior, and the frozen prior.

The actor's Gaussian lives in the prior's space divided by the action scale: with ``u ~ N(mean,
std)`` the env action is ``a = tanh(u)`` and the skill is ``z = scale * a``, so ``z ~ scale * u``
near the centre of the box. Dividing both Gaussians by the same scale leaves their KL unchanged.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN, Actor, SACPolicy
from torch import nn

from sb3_skip.skills.checkpoint import SkillCheckpoint
from sb3_skip.skills.model import gaussian_log_prob, mixture_params, mlp


def prior_spec_from_checkpoint(
    checkpoint: SkillCheckpoint, scale: float | np.ndarray | None = None, std_scale: float = 1.0
) -> dict[str, Any]:
    """The architecture, normalisation and action scale of a checkpoint's prior (no weights).

    For skills the prior is p(z | s) and the scale maps the action box to z; for a flat behaviour
    prior p(u | s) over pre-tanh actions the scale is 1. ``std_scale`` multiplies the prior's std
    (see :class:`~sb3_skip.algos.prior_sac.PriorSAC`'s ``prior_std_scale``).
    """
    if isinstance(std_scale, bool) or not (isinstance(std_scale, numbers.Real) and math.isfinite(std_scale) and std_scale > 0):
        raise ValueError(
            f"prior_std_scale={std_scale!r}: the factor on the prior's std must be a number > 0 (1 = the prior as learned)."
        )
    config = checkpoint.config
    if config.kind == "skills":
        out_dim, hidden, layers = config.latent_dim, config.hidden, 6
        if scale is None:
            scale = checkpoint.latent_scale if checkpoint.latent_scale is not None else 2.0
    else:
        out_dim, hidden, layers = config.action_dim, 2 * config.hidden, 2
        scale = 1.0 if scale is None else scale
    return {
        "kind": config.kind,
        "obs_dim": config.obs_dim,
        "out_dim": out_dim,
        "hidden": hidden,
        "layers": layers,
        "mean": np.asarray(checkpoint.normalizer.mean, dtype=np.float32).tolist(),
        "std": np.asarray(checkpoint.normalizer.std, dtype=np.float32).tolist(),
        "clip": float(checkpoint.normalizer.clip),
        "scale": np.broadcast_to(np.asarray(scale, dtype=np.float32), (out_dim,)).tolist(),
        "std_scale": float(std_scale),
        "components": config.prior_components if config.kind == "skills" else 1,
    }


def prior_state_dict(checkpoint: SkillCheckpoint) -> dict[str, th.Tensor]:
    """The weights of a checkpoint's prior network, keyed for :class:`PriorNetwork.net`."""
    net = checkpoint.model.prior.net if checkpoint.config.kind == "skills" else checkpoint.model.net
    return net.state_dict()


class PriorNetwork(nn.Module):
    """A state-conditioned diagonal Gaussian, or mixture of them, with the prior's architecture and normalisation.

    :param spec: from :func:`prior_spec_from_checkpoint`; ``spec["components"]`` > 1 is a mixture
        (absent: one Gaussian, as in a model saved without the entry)
    """

    def __init__(self, spec: dict[str, Any]):
        super().__init__()
        self.components, self.out_dim = int(spec.get("components", 1)), spec["out_dim"]
        outputs = 2 * self.out_dim if self.components == 1 else self.components * (1 + 2 * self.out_dim)
        self.net = mlp(spec["obs_dim"], outputs, spec["hidden"], spec["layers"])
        self.register_buffer("obs_mean", th.tensor(spec["mean"]))
        self.register_buffer("obs_std", th.tensor(spec["std"]))
        self.register_buffer("log_scale", th.log(th.tensor(spec["scale"])))
        self.clip = spec["clip"]
        # A plain number, not a buffer, so that models saved before the option existed still load.
        self.log_std_scale = math.log(spec.get("std_scale", 1.0))

    def forward(self, obs: th.Tensor) -> tuple[th.Tensor, ...]:
        """Mean and log-std in the actor's (scaled pre-tanh) space; for a mixture the log weights (B, K)
        and each component's mean and log-std (B, K, out)."""
        x = th.clamp((obs.float() - self.obs_mean) / self.obs_std, -self.clip, self.clip)
        out = self.net(x)
        if self.components == 1:
            mean, log_std = out.chunk(2, dim=-1)
            return mean / self.log_scale.exp(), log_std - self.log_scale + self.log_std_scale
        log_weight, mean, log_std = mixture_params(out, self.components)  # as the skill model's MixturePrior
        return log_weight, mean / self.log_scale.exp(), log_std - self.log_scale + self.log_std_scale


class PriorActor(Actor):
    """SAC's squashed-Gaussian actor with the prior's network, so it can start as a copy of the prior.

    :param prior_spec: the prior's architecture, normalisation and scale
    """

    def __init__(self, *args: Any, prior_spec: dict[str, Any], **kwargs: Any):
        super().__init__(*args, **kwargs)
        if self.use_sde:
            raise ValueError("Prior-regularised SAC does not support gSDE (use_sde=True).")
        self.prior_spec = prior_spec
        # One Gaussian, even beside a mixture prior (whose hidden layers it then starts from).
        self.body = PriorNetwork({**prior_spec, "components": 1})
        # SAC's own trunk and heads are replaced by the prior-shaped network.
        self.latent_pi, self.mu, self.log_std = nn.Identity(), nn.Identity(), nn.Identity()

    def get_action_dist_params(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor, dict[str, th.Tensor]]:
        features = self.extract_features(obs, self.features_extractor)
        mean, log_std = self.body(features)
        return mean, th.clamp(log_std, LOG_STD_MIN, LOG_STD_MAX), {}

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["prior_spec"] = self.prior_spec
        return data


class PriorSACPolicy(SACPolicy):
    """SAC policy whose actor has the prior's shape, plus the frozen prior itself (saved in the zip).

    :param prior_spec: from :func:`prior_spec_from_checkpoint`
    :param kwargs: as for SB3's ``SACPolicy`` (``net_arch`` shapes the critics)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        prior_spec: dict[str, Any] | None = None,
        **kwargs: Any,
    ):
        if prior_spec is None:
            raise ValueError("PriorSACPolicy needs prior_spec: build the model with PriorSAC(skills=...).")
        if prior_spec["obs_dim"] != int(np.prod(observation_space.shape)) or prior_spec["out_dim"] != action_space.shape[0]:
            raise ValueError(
                f"The prior expects {prior_spec['obs_dim']}-dim observations and {prior_spec['out_dim']}-dim actions, "
                f"the env has {observation_space.shape} and {action_space.shape}."
            )
        self.prior_spec = prior_spec
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        self.prior = PriorNetwork(self.prior_spec).to(self.device)
        self.prior.requires_grad_(False)
        self.prior.eval()

    def make_actor(self, features_extractor=None) -> PriorActor:
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return PriorActor(**actor_kwargs, prior_spec=self.prior_spec).to(self.device)

    def set_training_mode(self, mode: bool) -> None:
        super().set_training_mode(mode)
        self.prior.eval()  # frozen, always

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["prior_spec"] = self.prior_spec
        return data

    def load_prior_weights(self, weights: dict[str, th.Tensor]) -> None:
        """Set the frozen prior's weights and start the actor as a copy of it.

        A mixture prior's actor takes its hidden layers only: its output layer (one Gaussian) is
        fitted to the mixture's moments before RL (:meth:`PriorSAC.fit_actor_to_prior`).
        """
        self.prior.net.load_state_dict(weights)
        if self.prior.components == 1:
            self.actor.body.net.load_state_dict(weights)
            return
        last = f"{len(self.prior.net) - 1}."
        missing, unexpected = self.actor.body.net.load_state_dict(
            {k: v for k, v in weights.items() if not k.startswith(last)}, strict=False
        )
        if unexpected or sorted(missing) != [f"{last}bias", f"{last}weight"]:
            raise RuntimeError(f"The actor's layers do not match the prior's hidden layers: {missing} {unexpected}.")

    def divergence(self, obs: th.Tensor, kl_cap: float, prior_std_floor: float) -> th.Tensor:
        """KL(pi(.|s) || p(.|s)) per state in the pre-tanh space, capped: analytic for a Gaussian prior,
        for a mixture estimated at one reparameterised draw of the actor (see :meth:`divergence_between`).

        The prior's std is floored (in the prior's own units) so that off-distribution states,
        where it may predict its minimum std, cannot blow the divergence up.
        """
        mean_pi, log_std_pi, _ = self.actor.get_action_dist_params(obs)
        gaussian_actions = None if self.prior.components == 1 else mean_pi + log_std_pi.exp() * th.randn_like(mean_pi)
        return self.divergence_between(mean_pi, log_std_pi, self.prior(obs), kl_cap, prior_std_floor, gaussian_actions)

    def divergence_between(
        self,
        mean_pi: th.Tensor,
        log_std_pi: th.Tensor,
        prior: tuple[th.Tensor, ...],
        kl_cap: float,
        prior_std_floor: float,
        gaussian_actions: th.Tensor | None = None,
    ) -> th.Tensor:
        """:meth:`divergence` from the actor's Gaussian and the prior's parameters (as :class:`PriorNetwork` gives them).

        A mixture has no closed-form KL: it is -H(pi) - log p(u) at ``gaussian_actions`` u ~ pi
        (pre-tanh, reparameterised), the entropy analytic, so only the cross-entropy is sampled.
        """
        floor = math.log(prior_std_floor) - self.prior.log_scale
        if len(prior) == 2:
            mean_p, log_std_p = prior
            log_std_p = th.maximum(log_std_p, floor)
            var_pi, var_p = (2 * log_std_pi).exp(), (2 * log_std_p).exp()
            kl = log_std_p - log_std_pi + (var_pi + (mean_pi - mean_p) ** 2) / (2 * var_p) - 0.5
            return kl.sum(dim=-1).clamp(max=kl_cap)
        if gaussian_actions is None:
            raise ValueError("The divergence to a mixture prior is estimated at a draw u ~ pi: pass gaussian_actions.")
        log_weight, mean_p, log_std_p = prior
        log_p = th.logsumexp(log_weight + gaussian_log_prob(gaussian_actions[:, None], mean_p, th.maximum(log_std_p, floor)), -1)
        entropy = (log_std_pi + 0.5 * math.log(2 * math.pi * math.e)).sum(dim=-1)
        return (-entropy - log_p).clamp(max=kl_cap)

    def prior_moments(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Mean and log-std of the Gaussian with the prior's first two moments per dimension (the prior
        itself when it is one Gaussian)."""
        prior = self.prior(obs)
        if len(prior) == 2:
            return prior
        log_weight, means, log_stds = prior
        weight = log_weight.exp()[..., None]
        mean = (weight * means).sum(dim=1)
        variance = (weight * ((2 * log_stds).exp() + (means - mean[:, None]) ** 2)).sum(dim=1)
        return mean, 0.5 * variance.log()

    @th.no_grad()
    def sample_prior(self, obs: th.Tensor) -> th.Tensor:
        """Actions in [-1, 1] drawn from the prior (tanh of a Gaussian sample; a mixture's component by weight)."""
        prior = self.prior(obs)
        if len(prior) == 2:
            mean, log_std = prior
        else:
            log_weight, means, log_stds = prior
            pick, rows = th.multinomial(log_weight.exp(), 1)[:, 0], th.arange(obs.shape[0], device=obs.device)
            mean, log_std = means[rows, pick], log_stds[rows, pick]
        return th.tanh(mean + log_std.exp() * th.randn_like(mean))
