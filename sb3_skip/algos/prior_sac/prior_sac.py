"""Prior-regularised SAC (SPiRL's skill-prior RL, used by SkiP for skill execution).

Pertsch, Lee, Lim. "Accelerating Reinforcement Learning with Learned Skill Priors", CoRL 2020
(Algorithm 1); Wang et al. "Skill Preferences", CoRL 2021 (skill execution phase).

SAC with the entropy bonus replaced by the divergence D(s) = KL(pi(.|s) || p(.|s)) to a frozen
learned prior: critic target ``r + gamma (1 - d) [min Q'(s', a') - alpha D(s')]``, actor loss
``alpha D(s) - min Q(s, a~)``, and alpha tuned so that D stays near a target divergence. The actor
starts as a copy of the prior and warm-up actions are sampled from the prior.

``divergence_in_target=False`` drops ``- alpha D(s')`` from the critic's target, so Q is the value of
the reward alone and the divergence shapes only the actor, state by state. The kitchen's time limits
are bootstrapped (truncation is not termination), so with the term the divergence ahead of a state
weighs about ``alpha / (1 - gamma)`` = 100 alpha per nat and skill, for as long as the episode goes on;
on a task whose first subtask does not end the episode (kb), a few tenths of a nat more per skill
after one subtask than after another outweigh the task reward of 1 for doing it.

``time_limits_as_terminals=True`` stores a time-limit truncation as a terminal, as SPiRL's and SkiP's
samplers do (their target is ``r + (1 - done) gamma V'`` with ``done`` forced at the rollout's limit);
SB3's default bootstraps through it. The kitchen's observation holds no clock, so a terminal at the
limit is not Markov: the same state is worth its remaining rewards early in an episode and nothing
at its last step, and the critic learns their average. What it buys: every cost per skill (the
divergence in the target, the preference reward's offset of -1) is summed over the skills left in the
episode (at most 20-28), not over an endless future (``1 / (1 - gamma)`` = 100 skills), so the values
stay on the scale of the task's reward and an early success is worth the skills it saves. Either
way is a setting; ``sac.yml`` chooses by the task suite (docs/design.md section 6).

SPiRL's prior is one Gaussian, and D is its analytic KL to the actor's. A mixture prior (skills
extracted with ``--prior-components K``, :class:`~sb3_skip.skills.model.MixturePrior`) has a mode
per way to go on from a state, where one Gaussian sits between them; D is then estimated at the
actor's reparameterised draw (-H(pi) - log p(u), the entropy analytic), and the actor, still one
Gaussian, starts from the prior's hidden layers and is fitted to the mixture's moments before RL. With a skill
checkpoint the actions are skills (use it on :class:`~sb3_skip.wrappers.SkillEnv`); with a flat
behaviour-prior checkpoint (``sb3-skip extract --model flat``) they are atomic actions: the
flat-prior baseline.
"""

from __future__ import annotations

import math
import os
from typing import Any, ClassVar

import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, Schedule
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

from sb3_skip.algos.prior_sac.policies import PriorSACPolicy, prior_spec_from_checkpoint, prior_state_dict
from sb3_skip.skills.checkpoint import SkillCheckpoint
from sb3_skip.skills.model import gaussian_kl


def resolve_target_divergence(target_divergence: float | str, skills: SkillCheckpoint) -> float:
    """The target divergence as a number: ``"auto"`` reads the checkpoint's measured ``prior_divergence``."""
    if isinstance(target_divergence, str):
        if target_divergence != "auto":
            raise ValueError(f"target_divergence={target_divergence!r}: pass a number of nats or 'auto'.")
        if skills.prior_divergence is None:
            raise ValueError(
                "target_divergence='auto' reads the skill checkpoint's prior_divergence, which this checkpoint "
                "lacks (a flat prior, or skills extracted before it was measured): pass a number instead "
                "(SPiRL's is 5.0), or extract the skills again."
            )
        return float(skills.prior_divergence)
    if not math.isfinite(target_divergence) or target_divergence < 0:
        raise ValueError(f"target_divergence={target_divergence}: the divergence is in nats, a number >= 0.")
    return float(target_divergence)


def _timeout_handling(replay_buffer_kwargs: dict[str, Any] | None, time_limits_as_terminals: bool) -> dict[str, Any]:
    """The replay buffer's kwargs with ``handle_timeout_termination`` set from ``time_limits_as_terminals``."""
    kwargs = dict(replay_buffer_kwargs or {})
    wanted = not time_limits_as_terminals
    if kwargs.get("handle_timeout_termination", wanted) != wanted:
        raise ValueError(
            f"time_limits_as_terminals={time_limits_as_terminals} contradicts replay_buffer_kwargs' "
            f"handle_timeout_termination={kwargs['handle_timeout_termination']}: set only time_limits_as_terminals."
        )
    kwargs["handle_timeout_termination"] = wanted
    return kwargs


class PriorSAC(SAC):
    """SAC regularised toward a learned prior (see the module docstring).

    :param policy: ``"PriorSACPolicy"`` (or the class)
    :param env: the env (a skill env for skill priors, the atomic env for a flat prior)
    :param skills: skill / behaviour-prior checkpoint (object or path); ``None`` = the embedded
        default skills. Only needed to create a model: a loaded model carries its prior.
    :param target_divergence: the divergence alpha is tuned toward (delta), or ``"auto"``: the skill
        checkpoint's ``prior_divergence``, how far from the prior the data's own skills lie (a lower
        KL weight beta at extraction gives sharper posteriors, so the same skill costs more nats)
    :param alpha_init: initial alpha
    :param learn_alpha: tune alpha (else keep ``alpha_init``)
    :param alpha_max: a ceiling on alpha (None: none), the initial value included: the tuning lowers it
        freely while the policy stays near the prior, but cannot raise it past this when the policy strays
        (the tuned alpha otherwise climbs to 1.5 on kb with preferences, and the first subtask is lost)
    :param kl_cap: each state's divergence is capped at this value
    :param prior_std_floor: floor on the prior's std inside the divergence (prior units)
    :param prior_std_scale: factor on the prior's std (a temperature), applied to the warm-up samples,
        the actor's initial std (it starts as a copy of the prior) and the prior inside the divergence.
        Skills extracted with a low KL weight have a narrow prior (docs/design.md section 6): 2 lets
        the agent reach skills the prior ranks unlikely; 1 = the prior as learned
    :param latent_scale: override of the checkpoint's action-box scale
    :param prior_fit_steps: with a mixture prior (skills extracted with ``--prior-components K``), the
        actor's gradient steps toward the prior before RL (:meth:`fit_actor_to_prior`); unused otherwise
    :param divergence_in_target: subtract ``alpha D(s')`` in the critic's target (SPiRL's soft value);
        ``False``: the critic learns the reward's value alone and the divergence acts on the actor only
        (module docstring)
    :param time_limits_as_terminals: store a time-limit truncation in the replay buffer as a terminal,
        as SPiRL's and SkiP's samplers do (``done = True`` at the rollout's limit), so the critic bootstraps
        nothing past the episode's end; ``False``: SB3's default (``handle_timeout_termination``),
        bootstrapping through truncation (module docstring)
    :param kwargs: everything else as for SB3's ``SAC`` (``ent_coef`` and ``target_entropy`` are unused)
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"PriorSACPolicy": PriorSACPolicy, "MlpPolicy": PriorSACPolicy}
    policy: PriorSACPolicy

    def __init__(
        self,
        policy: str | type[PriorSACPolicy] = "PriorSACPolicy",
        env: GymEnv | str | None = None,
        skills: SkillCheckpoint | str | os.PathLike | None = None,
        target_divergence: float | str = 5.0,
        alpha_init: float = 1.0,
        learn_alpha: bool = True,
        alpha_max: float | None = None,
        kl_cap: float = 50.0,
        prior_std_floor: float = 0.05,
        prior_std_scale: float = 1.0,
        latent_scale: float | None = None,
        prior_fit_steps: int = 2000,
        divergence_in_target: bool = True,
        time_limits_as_terminals: bool = False,
        learning_rate: float | Schedule = 3e-4,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ):
        self.target_divergence = target_divergence
        self.alpha_init = alpha_init
        self.learn_alpha = learn_alpha
        if alpha_max is not None and (
            isinstance(alpha_max, bool) or not isinstance(alpha_max, (int, float)) or not alpha_max > 0
        ):
            raise ValueError(f"alpha_max={alpha_max!r}: the ceiling on alpha is a number > 0, or None for none.")
        self.alpha_max = alpha_max
        self.kl_cap = kl_cap
        self.prior_std_floor = prior_std_floor
        if isinstance(prior_fit_steps, bool) or not isinstance(prior_fit_steps, int) or prior_fit_steps < 0:
            raise ValueError(
                f"prior_fit_steps={prior_fit_steps!r}: the actor's fit to a mixture prior takes an integer >= 0 steps."
            )
        self.prior_fit_steps = prior_fit_steps
        if not isinstance(divergence_in_target, bool):
            raise ValueError(f"divergence_in_target={divergence_in_target!r}: pass True or False.")
        self.divergence_in_target = divergence_in_target
        if not isinstance(time_limits_as_terminals, bool):
            raise ValueError(f"time_limits_as_terminals={time_limits_as_terminals!r}: pass True or False.")
        self.time_limits_as_terminals = time_limits_as_terminals
        kwargs["replay_buffer_kwargs"] = _timeout_handling(kwargs.get("replay_buffer_kwargs"), time_limits_as_terminals)
        self._actor_fitted = False
        self._skills = None
        policy_kwargs = dict(kwargs.pop("policy_kwargs", None) or {})
        if _init_setup_model:
            from sb3_skip.wrappers.skill_env import load_skills

            self._skills = load_skills(skills)
            policy_kwargs["prior_spec"] = prior_spec_from_checkpoint(self._skills, latent_scale, prior_std_scale)
            self.target_divergence = resolve_target_divergence(target_divergence, self._skills)
        kwargs.pop("ent_coef", None)
        super().__init__(
            policy, env, learning_rate=learning_rate, policy_kwargs=policy_kwargs, ent_coef=1.0, _init_setup_model=False, **kwargs
        )
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        super()._setup_model()
        # alpha replaces SAC's entropy coefficient.
        alpha = min(self.alpha_init, self.alpha_max) if self.alpha_max is not None else self.alpha_init
        self.log_alpha = th.log(th.ones(1, device=self.device) * alpha).requires_grad_(self.learn_alpha)
        self.alpha_optimizer = th.optim.Adam([self.log_alpha], lr=self.lr_schedule(1)) if self.learn_alpha else None
        if self._skills is not None:
            self.policy.load_prior_weights(prior_state_dict(self._skills))
            self._skills = None

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_skills", "alpha_optimizer"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, tensors = super()._get_torch_save_params()
        extra = ["alpha_optimizer"] if self.learn_alpha else []
        return [*state_dicts, *extra], [*tensors, "log_alpha"]

    def _sample_action(self, learning_starts: int, action_noise=None, n_envs: int = 1):
        if self.num_timesteps < learning_starts:
            # Warm-up from the prior instead of uniform actions: random skills are mostly useless.
            obs, _ = self.policy.obs_to_tensor(self._last_obs)
            scaled = self.policy.sample_prior(obs).cpu().numpy()
            return self.policy.unscale_action(scaled), scaled
        return super()._sample_action(learning_starts, action_noise, n_envs)

    def act_and_diverge(self, obs: th.Tensor, prior: tuple[th.Tensor, ...] | None = None) -> tuple[th.Tensor, th.Tensor]:
        """Reparameterised actions a~pi(.|s) and D(s) (shape (B, 1)) from one actor pass.

        :param obs: the states
        :param prior: the prior's parameters on ``obs`` (what ``policy.prior`` gives) when already computed
        """
        mean, log_std, _ = self.actor.get_action_dist_params(obs)
        actions = self.actor.action_dist.actions_from_params(mean, log_std)  # the log-prob is not needed
        prior = self.policy.prior(obs) if prior is None else prior
        divergence = self.policy.divergence_between(
            mean, log_std, prior, self.kl_cap, self.prior_std_floor, self.actor.action_dist.gaussian_actions
        )
        return actions, divergence.reshape(-1, 1)

    def fit_actor_to_prior(self, batch_size: int) -> None:
        """Fit a mixture prior's actor to the prior before RL: ``prior_fit_steps`` steps on the warm-up's states.

        The actor is one Gaussian and starts from the prior's hidden layers with a fresh output
        layer, fitted to the mixture's moments (the Gaussian closest to the prior in KL(p || pi);
        the loss is that Gaussian's analytic KL to the actor, a regression). Where one mode
        dominates, as in most states, that is the mode; where several subtasks may come next it
        lies between them, as a one-Gaussian prior's copy would, and every mode is then downhill in
        D for the critic to choose among. As many steps on D itself (mode-seeking, sampled) leave D
        higher, much of the target divergence spent before RL (docs/design.md section 6). It needs
        the warm-up's states, so it runs at the first update: evaluations before ``learning_starts``
        see the unfitted actor.
        """
        for _ in range(self.prior_fit_steps):
            obs = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env).observations
            loss = self.moments_fit_loss(obs)
            self.actor.optimizer.zero_grad()
            loss.backward()
            self.actor.optimizer.step()
        self._actor_fitted = True
        if self.prior_fit_steps:
            self.logger.record("train/prior_fit_kl", float(loss.detach()))

    def moments_fit_loss(self, obs: th.Tensor) -> th.Tensor:
        """The loss of :meth:`fit_actor_to_prior`: the analytic KL from the prior's moment-matched
        Gaussian to the actor's, summed over dimensions, averaged over ``obs``."""
        with th.no_grad():
            target_mean, target_log_std = self.policy.prior_moments(obs)
        mean, log_std, _ = self.actor.get_action_dist_params(obs)
        return gaussian_kl(target_mean, target_log_std, mean, log_std).sum(dim=-1).mean()

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.alpha_optimizer is not None:
            optimizers.append(self.alpha_optimizer)
        self._update_learning_rate(optimizers)
        if self.policy.prior.components > 1 and not getattr(self, "_actor_fitted", False):
            self.fit_actor_to_prior(batch_size)
        alphas, alpha_losses, divergences, actor_losses, critic_losses = [], [], [], [], []
        for gradient_step in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = data.discounts if data.discounts is not None else self.gamma
            # The frozen prior on s and s' in one pass: the update's only extra cost over SAC's.
            with th.no_grad():
                prior = self.policy.prior(th.cat([data.observations, data.next_observations]))
            n = data.observations.shape[0]
            prior_now, prior_next = tuple(p[:n] for p in prior), tuple(p[n:] for p in prior)
            actions_pi, divergence = self.act_and_diverge(data.observations, prior_now)
            alpha = th.exp(self.log_alpha.detach())
            alphas.append(alpha.item())
            divergences.append(divergence.mean().item())
            if self.alpha_optimizer is not None:
                # Raise alpha while the policy strays further than the target from the prior.
                alpha_loss = (self.log_alpha * (self.target_divergence - divergence).detach()).mean()
                self.alpha_optimizer.zero_grad()
                alpha_loss.backward()
                self.alpha_optimizer.step()
                if getattr(self, "alpha_max", None) is not None:  # a model saved before the ceiling existed has none
                    with th.no_grad():
                        self.log_alpha.clamp_(max=math.log(self.alpha_max))
                alpha_losses.append(alpha_loss.item())

            with th.no_grad():
                next_actions, next_divergence = self.act_and_diverge(data.next_observations, prior_next)
                next_q = th.cat(self.critic_target(data.next_observations, next_actions), dim=1)
                next_q = th.min(next_q, dim=1, keepdim=True)[0]
                if self.divergence_in_target:
                    next_q = next_q - alpha * next_divergence
                target_q = data.rewards + (1 - data.dones) * discounts * next_q
            current_q = self.critic(data.observations, data.actions)
            critic_loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            q_pi = th.min(th.cat(self.critic(data.observations, actions_pi), dim=1), dim=1, keepdim=True)[0]
            actor_loss = (alpha * divergence - q_pi).mean()
            actor_losses.append(actor_loss.item())
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()

            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/alpha", float(np.mean(alphas)))
        self.logger.record("train/divergence", float(np.mean(divergences)))
        self.logger.record("train/actor_loss", float(np.mean(actor_losses)))
        self.logger.record("train/critic_loss", float(np.mean(critic_losses)))
        if alpha_losses:
            self.logger.record("train/alpha_loss", float(np.mean(alpha_losses)))
