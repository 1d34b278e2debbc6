"""The skill model: SPiRL's closed-loop skill VAE with a learned skill prior, as used by SkiP.

Pertsch, Lee, Lim. "Accelerating Reinforcement Learning with Learned Skill Priors", CoRL 2020;
Wang et al. "Skill Preferences", CoRL 2021.

- posterior q(z | s_0..H-1, a_0..H-1): embedding, LSTM, diagonal Gaussian from the last output
  (SPiRL's), or an MLP on the whole flattened window (``posterior="mlp"``; see below);
- decoder p(a_t | s_t, z) applied at every step with the current state (closed loop), or SPiRL's
  original open-loop LSTM decoder on (a_{t-1}, z) that never sees the state;
- skill prior p(z | s_0) fitted to the detached posterior, so it does not shape the encoder: one
  diagonal Gaussian (SPiRL's) or a mixture of K (``prior_components``; see below);
- beta-VAE loss. Every term of a window's loss is multiplied by that window's weight.

The decoder is trained as it is executed. Execution squashes the decoder's output with tanh
(:meth:`ClosedLoopDecoder.act`, :class:`~sb3_skip.skills.execution.SkillDecoder`), so the
reconstruction term scores ``tanh(output)`` against the recorded action, a unit-variance Gaussian on
the executed action. A loss on the raw output (SPiRL's) teaches the decoder to emit 0.98 for a
saturated command, which executes as tanh(0.98) = 0.75: the scripted expert's gripper command is
always +-1, so such a skill never closes the gripper fully, and it executes every large arm command
short of the demonstration's. A tanh-Gaussian likelihood (a Gaussian on atanh(a)) would score the
same executed action, but it needs the recorded actions clipped off +-1, and its error grows without
bound toward the clip (atanh(0.999) - atanh(0.98) = 1.5 for an executed difference of 0.02):
saturated entries would dominate the loss for differences that execution cannot see. The squared
error of the executed action weighs every entry by what it does in the env.

The kitchen's closed-loop decoder sees the joint positions only (``decoder_state``; D4RL's kitchen
state, which SPiRL and SkiP decoded from, has no velocities either). FrankaKitchen-v1's observation
holds the joint velocities, and its servo makes them track the last command: the velocity predicts
the next action almost exactly (the smoothed expert changes a command by at most 0.05 a step), so a
decoder that sees it learns to continue the current motion and barely reads z. Trained on the
recorded states that looks accurate; executed, the decoder's own motion is what it continues, and
from the kitchen's rest state, where every subtask starts alike, it drifts into the motion of the
common first subtasks (the copycat problem of behaviour cloning from history; docs/design.md
section 4 has the numbers).

The posterior can be an MLP on the flattened window instead of SPiRL's LSTM (extraction's default).
The window has a fixed length H, so nothing needs recurrence, and the LSTM's ten sequential steps are
the slowest part of a training step on a CPU; only training runs the posterior (RL acts with the
decoder and the prior), and the MLP's skills are at least as faithful (docs/design.md section 4).

The prior can be a mixture of K diagonal Gaussians (``prior_components``; SPiRL's is one). Every
kitchen episode starts from the same state, and the demonstrations go on from it to one of seven
subtasks, so the posterior skills of their first windows form up to seven tight groups. One Gaussian
fitted by KL(q || p) (mode-covering) centres between the groups, and a draw from it lies inside none
of them: a blended skill that does no subtask (docs/design.md section 4 has the numbers). The same
holds wherever several subtasks may come next. A mixture is fitted by maximum likelihood of the
detached posterior's draws (its KL has no closed form; the one-draw estimate's gradient is the
cross-entropy's). Its parameters come from a fork of the RNG, after the one-Gaussian prior's draws,
and nothing of the prior reaches the posterior or the decoder, so an extraction of the same seed
trains the same posterior and decoder bit for bit: the mixture changes the prior alone. Extraction's
default is seven components, one per subtask that can come first; the model's own default is one,
which is what a checkpoint without the setting holds.

The hidden layers use LayerNorm where SPiRL uses BatchNorm: batch statistics would mix the
noisy windows into the normalisation of the structured ones, so a window of weight 0 would still
change the gradient. LayerNorm is per sample and behaves the same in training and execution.

Also here: the single-step Gaussian behaviour prior p(a | s) of the flat-prior baseline.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch as th
from torch import nn

from sb3_skip.skills.config import POSTERIORS

LOG_STD_MIN, LOG_STD_MAX = -10.0, 2.0


@dataclass
class SkillModelConfig:
    """Sizes and loss settings of a :class:`SkillModel` or :class:`BehaviourPrior`.

    :param obs_dim: state size
    :param action_dim: action size
    :param horizon: H, actions per skill
    :param latent_dim: size of z
    :param hidden: width of the hidden layers
    :param decoder: ``"closed_loop"`` (SkiP) or ``"open_loop"`` (SPiRL's original)
    :param kind: ``"skills"`` (skill VAE + prior) or ``"flat"`` (single-step behaviour prior)
    :param beta: weight of KL(q || N(0, I)), both terms averaged over their dimensions
    :param decoder_state: indices of the state entries the closed-loop decoder sees (``None``: all);
        the kitchen's default skills decode from joint positions only (module docstring: why)
    :param posterior: ``"lstm"`` (SPiRL's) or ``"mlp"``, an MLP of width ``2 * hidden`` on the
        flattened window (module docstring: why). The default here is ``"lstm"`` because a checkpoint
        without this entry holds an LSTM; extraction's own default
        (:class:`~sb3_skip.skills.config.ExtractionConfig`) is ``"mlp"``.
    :param prior_components: 1 (SPiRL's diagonal Gaussian prior) or K > 1, a mixture of K diagonal
        Gaussians (:class:`MixturePrior`; module docstring: why)
    """

    obs_dim: int
    action_dim: int
    horizon: int = 10
    latent_dim: int = 10
    hidden: int = 128
    decoder: str = "closed_loop"
    kind: str = "skills"
    beta: float = 1e-4
    decoder_state: tuple[int, ...] | None = None
    posterior: str = "lstm"
    prior_components: int = 1

    def __post_init__(self) -> None:
        if self.decoder not in ("closed_loop", "open_loop"):
            raise ValueError(f"decoder must be 'closed_loop' or 'open_loop', got {self.decoder!r}.")
        if self.posterior not in POSTERIORS:
            raise ValueError(f"posterior must be one of {POSTERIORS}, got {self.posterior!r}.")
        if self.kind not in ("skills", "flat"):
            raise ValueError(f"kind must be 'skills' or 'flat', got {self.kind!r}.")
        if isinstance(self.prior_components, bool) or not isinstance(self.prior_components, int) or self.prior_components < 1:
            raise ValueError(f"prior_components must be an integer >= 1, got {self.prior_components!r}.")
        if self.decoder_state is not None:
            self.decoder_state = tuple(int(i) for i in self.decoder_state)
            if not self.decoder_state or min(self.decoder_state) < 0 or max(self.decoder_state) >= self.obs_dim:
                raise ValueError(
                    f"decoder_state must be a non-empty list of state indices in [0, {self.obs_dim}), got {self.decoder_state}."
                )
            if self.decoder != "closed_loop":
                raise ValueError("decoder_state selects the closed-loop decoder's inputs; the open-loop decoder sees no state.")

    @property
    def decoder_obs_dim(self) -> int:
        """How many state entries the closed-loop decoder sees."""
        return self.obs_dim if self.decoder_state is None else len(self.decoder_state)

    def to_dict(self) -> dict:
        return asdict(self)


def mlp(in_dim: int, out_dim: int, hidden: int, layers: int) -> nn.Sequential:
    """``layers`` hidden layers of ``hidden`` units with LayerNorm and LeakyReLU(0.2)."""
    modules: list[nn.Module] = [nn.Linear(in_dim, hidden), nn.LeakyReLU(0.2)]
    for _ in range(layers):
        modules += [nn.Linear(hidden, hidden), nn.LayerNorm(hidden), nn.LeakyReLU(0.2)]
    modules.append(nn.Linear(hidden, out_dim))
    return nn.Sequential(*modules)


def gaussian_params(output: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """Split a network output into mean and clamped log-std."""
    mean, log_std = output.chunk(2, dim=-1)
    return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)


def mixture_params(output: th.Tensor, components: int) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """Split a network output (B, K * (1 + 2 * latent)) into log mixture weights (B, K) and each
    component's mean and clamped log-std (B, K, latent)."""
    log_weight = output[:, :components].log_softmax(dim=-1)
    mean, log_std = gaussian_params(output[:, components:].reshape(output.shape[0], components, -1))
    return log_weight, mean, log_std


def gaussian_log_prob(z: th.Tensor, mean: th.Tensor, log_std: th.Tensor) -> th.Tensor:
    """log N(z; mean, diag(std^2)), summed over the last dimension."""
    return (-0.5 * ((z - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(dim=-1)


def gaussian_kl(mean_q: th.Tensor, log_std_q: th.Tensor, mean_p: th.Tensor, log_std_p: th.Tensor) -> th.Tensor:
    """KL(q || p) of diagonal Gaussians, per dimension."""
    var_q, var_p = (2 * log_std_q).exp(), (2 * log_std_p).exp()
    return log_std_p - log_std_q + (var_q + (mean_q - mean_p) ** 2) / (2 * var_p) - 0.5


class SkillPosterior(nn.Module):
    """q(z | states, actions) over one window: SPiRL's LSTM, read at the last step."""

    def __init__(self, config: SkillModelConfig):
        super().__init__()
        self.embed = nn.Linear(config.obs_dim + config.action_dim, config.hidden)
        self.lstm = nn.LSTM(config.hidden, config.hidden, batch_first=True)
        self.head = nn.Linear(config.hidden, 2 * config.latent_dim)

    def forward(self, states: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        out, _ = self.lstm(self.embed(th.cat([states, actions], dim=-1)))
        return gaussian_params(self.head(out[:, -1]))


class MlpPosterior(nn.Module):
    """q(z | states, actions) over one window: an MLP on the whole window, flattened."""

    #: Hidden layers after the first (as :func:`mlp` counts them).
    LAYERS = 2

    def __init__(self, config: SkillModelConfig):
        super().__init__()
        self.horizon = config.horizon
        window = config.horizon * (config.obs_dim + config.action_dim)
        self.net = mlp(window, 2 * config.latent_dim, 2 * config.hidden, self.LAYERS)

    def forward(self, states: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        if states.shape[1] != self.horizon or actions.shape[1] != self.horizon:
            raise ValueError(
                f"the MLP posterior encodes windows of exactly {self.horizon} steps, got {states.shape[1]} states "
                f"and {actions.shape[1]} actions."
            )
        return gaussian_params(self.net(th.cat([states, actions], dim=-1).flatten(1)))


class ClosedLoopDecoder(nn.Module):
    """p(a_t | s_t, z): the same skill z decoded with the current state at every step.

    It sees the entries ``config.decoder_state`` of the state (all when ``None``).
    """

    def __init__(self, config: SkillModelConfig):
        super().__init__()
        self.net = mlp(config.decoder_obs_dim + config.latent_dim, config.action_dim, config.hidden, 5)
        index = None if config.decoder_state is None else th.as_tensor(config.decoder_state, dtype=th.long)
        # Not persistent: it is rebuilt from the config, and state dicts stay loadable either way.
        self.register_buffer("state_index", index, persistent=False)

    def decoder_input(self, states: th.Tensor) -> th.Tensor:
        """The state entries the decoder sees, for states of any leading shape."""
        return states if self.state_index is None else states.index_select(-1, self.state_index)

    def forward(self, states: th.Tensor, z: th.Tensor, actions: th.Tensor | None = None) -> th.Tensor:
        """Action means (before tanh) for states (B, H, obs) and skills (B, latent)."""
        z = z[:, None].expand(-1, states.shape[1], -1)
        return self.net(th.cat([self.decoder_input(states), z], dim=-1))

    def act(self, state: th.Tensor, z: th.Tensor) -> th.Tensor:
        """One executed action, tanh of the mean, for states (B, obs)."""
        return th.tanh(self.net(th.cat([self.decoder_input(state), z], dim=-1)))


class OpenLoopDecoder(nn.Module):
    """SPiRL's original decoder: an LSTM on (a_{t-1}, z) that never sees the state."""

    def __init__(self, config: SkillModelConfig):
        super().__init__()
        self.action_dim = config.action_dim
        self.lstm = nn.LSTM(config.action_dim + config.latent_dim, config.hidden, batch_first=True)
        self.head = nn.Linear(config.hidden, config.action_dim)

    def forward(self, states: th.Tensor, z: th.Tensor, actions: th.Tensor | None = None) -> th.Tensor:
        """Action means for a window; with ``actions`` the previous true action is fed (teacher forcing)."""
        steps = states.shape[1]
        if actions is None:
            return self.rollout(z, steps)
        previous = th.cat([th.zeros_like(actions[:, :1]), actions[:, :-1]], dim=1)
        out, _ = self.lstm(th.cat([previous, z[:, None].expand(-1, steps, -1)], dim=-1))
        return self.head(out)

    def rollout(self, z: th.Tensor, steps: int) -> th.Tensor:
        """Decode a whole skill autoregressively from its own previous actions."""
        action = th.zeros(z.shape[0], 1, self.action_dim, device=z.device)
        state, outputs = None, []
        for _ in range(steps):
            out, state = self.lstm(th.cat([action, z[:, None]], dim=-1), state)
            mean = self.head(out)
            outputs.append(mean)
            action = th.tanh(mean)
        return th.cat(outputs, dim=1)


class SkillPrior(nn.Module):
    """p(z | s_0): where skills start, as a diagonal Gaussian."""

    def __init__(self, config: SkillModelConfig):
        super().__init__()
        self.net = mlp(config.obs_dim, 2 * config.latent_dim, config.hidden, 6)

    def forward(self, state: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return gaussian_params(self.net(state))

    def divergence(self, mean_q: th.Tensor, log_std_q: th.Tensor, z: th.Tensor, state: th.Tensor) -> th.Tensor:
        """KL(q || p(. | state)) averaged over the latent dimensions, shape (B,); analytic (``z`` is unused)."""
        mean_p, log_std_p = self(state)
        return gaussian_kl(mean_q, log_std_q, mean_p, log_std_p).mean(dim=1)


class MixturePrior(nn.Module):
    """p(z | s_0) as a mixture of K diagonal Gaussians whose weights, means and stds depend on the state.

    :param config: sizes; ``config.prior_components`` is K
    """

    def __init__(self, config: SkillModelConfig):
        super().__init__()
        self.components, self.latent_dim = config.prior_components, config.latent_dim
        self.net = mlp(config.obs_dim, self.components * (1 + 2 * config.latent_dim), config.hidden, 6)

    def forward(self, state: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Log mixture weights (B, K), means and log-stds (B, K, latent)."""
        return mixture_params(self.net(state), self.components)

    def log_prob(self, z: th.Tensor, state: th.Tensor) -> th.Tensor:
        """log p(z | state) for skills (B, latent), shape (B,)."""
        log_weight, mean, log_std = self(state)
        return th.logsumexp(log_weight + gaussian_log_prob(z[:, None], mean, log_std), dim=-1)

    def divergence(self, mean_q: th.Tensor, log_std_q: th.Tensor, z: th.Tensor, state: th.Tensor) -> th.Tensor:
        """KL(q || p(. | state)) averaged over the latent dimensions, shape (B,), estimated at one draw z ~ q.

        Its gradient is that of the cross-entropy -log p(z | state): maximum likelihood of the
        posterior's draws (no closed form exists for a mixture).
        """
        return (gaussian_log_prob(z, mean_q, log_std_q) - self.log_prob(z, state)) / self.latent_dim


class SkillModel(nn.Module):
    """Skill VAE (posterior + decoder) with a learned state-conditioned skill prior.

    States are expected normalised (see :class:`~sb3_skip.skills.windows.StateNormalizer`).

    :param config: sizes and loss settings
    """

    def __init__(self, config: SkillModelConfig):
        super().__init__()
        self.config = config
        self.posterior = SkillPosterior(config) if config.posterior == "lstm" else MlpPosterior(config)
        self.decoder = ClosedLoopDecoder(config) if config.decoder == "closed_loop" else OpenLoopDecoder(config)
        self.prior: SkillPrior | MixturePrior = SkillPrior(config)
        if config.prior_components > 1:
            # Drawn from a fork of the RNG, after the one-Gaussian prior's draws: the posterior and
            # decoder then train exactly as beside that prior (same seed, same noise), so a mixture
            # changes the prior alone (a test checks it).
            with th.random.fork_rng(devices=[]):
                self.prior = MixturePrior(config)

    def losses(
        self, states: th.Tensor, actions: th.Tensor, generator: th.Generator | None = None, fit_prior: bool = True
    ) -> dict[str, th.Tensor]:
        """Per-window loss terms for states (B, H + 1, obs) and actions (B, H, act), each of shape (B,).

        With ``fit_prior=False`` the prior term is 0 (the prior is fitted elsewhere, on other data); since
        the prior sees the posterior detached, the posterior's and decoder's gradients are the same.
        """
        horizon = self.config.horizon
        mean_q, log_std_q = self.posterior(states[:, :horizon], actions)
        noise = th.randn(mean_q.shape, generator=generator, device=mean_q.device)
        z = mean_q + log_std_q.exp() * noise
        executed = th.tanh(self.decoder(states[:, :horizon], z, actions))
        # Unit-variance Gaussian NLL of the executed (tanh-squashed) action, up to a constant,
        # averaged over time and action dims (module docstring: why not the raw output).
        reconstruction = 0.5 * ((executed - actions) ** 2).mean(dim=(1, 2))
        kl = gaussian_kl(mean_q, log_std_q, th.zeros_like(mean_q), th.zeros_like(log_std_q)).mean(dim=1)
        if fit_prior:
            prior = self.prior.divergence(mean_q.detach(), log_std_q.detach(), z.detach(), states[:, 0])
        else:
            prior = th.zeros_like(reconstruction)
        return {"reconstruction": reconstruction, "kl": kl, "prior": prior}

    def window_loss(self, terms: dict[str, th.Tensor]) -> th.Tensor:
        """The whole loss of each window (before weighting)."""
        return terms["reconstruction"] + self.config.beta * terms["kl"] + terms["prior"]

    @th.no_grad()
    def prior_divergence(
        self, mean_q: th.Tensor, log_std_q: th.Tensor, state: th.Tensor, draws: int = 16, seed: int = 0
    ) -> th.Tensor:
        """KL(q(z | window) || p(z | s_0)) summed over the latent dimensions, per window, shape (B,).

        :param mean_q: the windows' posterior means (B, latent)
        :param log_std_q: their log-stds
        :param state: the windows' (normalised) first states s_0
        Analytic for the Gaussian prior; for a mixture the mean of ``draws`` one-draw estimates
        (draws from a generator seeded with ``seed``, so the global RNG is not touched).
        """
        if isinstance(self.prior, SkillPrior):
            mean_p, log_std_p = self.prior(state)
            return gaussian_kl(mean_q, log_std_q, mean_p, log_std_p).sum(dim=1)
        generator = th.Generator().manual_seed(seed)
        estimates = []
        for _ in range(draws):
            z = mean_q + log_std_q.exp() * th.randn(mean_q.shape, generator=generator)
            estimates.append(self.prior.divergence(mean_q, log_std_q, z, state))
        return th.stack(estimates).mean(dim=0) * self.config.latent_dim

    @th.no_grad()
    def encode_mean(self, states: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """Posterior means of windows."""
        return self.posterior(states[:, : self.config.horizon], actions)[0]


class BehaviourPrior(nn.Module):
    """Single-step Gaussian behaviour prior p(u | s) over pre-tanh actions u = atanh(a) (flat baseline).

    :param config: sizes (``horizon`` and ``latent_dim`` are unused)
    """

    #: Actions are clipped to this before atanh.
    ACTION_CLIP = 0.999

    def __init__(self, config: SkillModelConfig):
        super().__init__()
        self.config = config
        self.net = mlp(config.obs_dim, 2 * config.action_dim, 2 * config.hidden, 2)

    def forward(self, state: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return gaussian_params(self.net(state))

    def losses(self, states: th.Tensor, actions: th.Tensor, generator: th.Generator | None = None) -> dict[str, th.Tensor]:
        """Gaussian NLL of every action of each window, averaged, shape (B,)."""
        mean, log_std = self(states[:, :-1])
        u = th.atanh(actions.clamp(-self.ACTION_CLIP, self.ACTION_CLIP))
        nll = log_std + 0.5 * ((u - mean) / log_std.exp()) ** 2
        return {"nll": nll.mean(dim=(1, 2))}

    def window_loss(self, terms: dict[str, th.Tensor]) -> th.Tensor:
        return terms["nll"]


def build_model(config: SkillModelConfig) -> nn.Module:
    """The model a config describes."""
    return SkillModel(config) if config.kind == "skills" else BehaviourPrior(config)
