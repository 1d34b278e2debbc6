"""Which skill z reproduces a window: the posterior network's mean, refined by gradient steps.

The posterior network q(z | window) is amortised: one network guesses z for every window, and its
guess is not the z with which the decoder reproduces the window best. A few gradient steps on z
alone, from the network's guess, find a better one: semi-amortised inference (Kim et al.,
"Semi-Amortized Variational Autoencoders", ICML 2018). The objective is the model's own on the
window: the squared error of the executed action tanh(decoder(s_t, z)) on the window's recorded
states, plus the KL to N(0, I) at the model's beta. It sees only what the posterior network sees
(the window's states and actions), not the simulator. z is kept inside the skill env's action box
(``bound``, the checkpoint's ``latent_scale``): a skill outside it is one no agent can choose.

Refined means reproduce one window better than the network's, below the expert's own noise floor
on some subtasks (they fit part of the window's noise draw), but replay worse, because a replay's
windows run from states that drift from the recorded ones; training the posterior network further,
the decoder and prior frozen, does not find them (docs/notebook.md, "The posterior network's gap").
So this is a measuring tool, not a default: it says what the decoder can do when asked for one
window, and the fidelity benchmark uses it only when asked (``--refine-steps``).

Nothing here changes the skills: the decoder, the prior and the skill box are the checkpoint's.
"""

from __future__ import annotations

import numpy as np
import torch as th

from sb3_skip.skills.model import SkillModel

#: Adam step size on z (z's spread in the skill box is of order 1).
REFINE_LR = 0.05


def refined_posterior_means(
    model: SkillModel,
    states: th.Tensor,
    actions: th.Tensor,
    steps: int,
    bound: np.ndarray | None = None,
    lr: float = REFINE_LR,
    samples: int = 0,
    pull: float = 0.0,
) -> th.Tensor:
    """Posterior means of windows refined by ``steps`` Adam steps on each window's own objective.

    :param model: a skill model with a closed-loop decoder
    :param states: normalised states (B, H (+ 1), obs) of the windows
    :param actions: actions (B, H, act) of the windows
    :param steps: gradient steps (0: the network's means as they are, not clipped to ``bound``: what
        the fidelity benchmark executes without ``--refine-steps``)
    :param bound: per-dimension bound of |z| (the skill box) that refined means keep to; ``None``: unbounded
    :param lr: Adam's step size
    :param samples: 0: score z itself; n > 0: the error's mean over n draws of z + std_q * noise
        (SA-VAE's expected objective under the posterior's own spread; fixed draws, seed 0)
    :param pull: weight of a pull back toward the network's mean, ``(z - mean)^2 / (2 var_q)``
        averaged over dimensions (0: none)
    :return: z of shape (B, latent)
    """
    if steps < 0 or samples < 0 or pull < 0:
        raise ValueError(f"Refinement steps, samples and pull must be >= 0, got {steps}, {samples} and {pull}.")
    if model.config.decoder != "closed_loop":
        raise ValueError("Refined posterior means need a closed-loop decoder (it scores z on the window's states).")
    horizon = model.config.horizon
    states = states[:, :horizon]
    with th.no_grad():
        mean, log_std = model.posterior(states, actions)
    if steps == 0:
        return mean
    limit = None if bound is None else th.as_tensor(np.asarray(bound), dtype=mean.dtype)
    z = mean.clone() if limit is None else th.maximum(th.minimum(mean, limit), -limit)
    frozen = [p for p in model.decoder.parameters() if p.requires_grad]
    for p in frozen:  # no weight gradients: only z moves
        p.requires_grad_(False)
    try:
        z.requires_grad_(True)
        optimizer = th.optim.Adam([z], lr=lr)
        variance = (2 * log_std).exp()
        generator = th.Generator().manual_seed(0)
        for _ in range(steps):
            reconstruction = _reconstruction(model, states, actions, z, log_std, samples, generator)
            kl = 0.5 * (variance + z**2 - 1 - 2 * log_std).mean(dim=1)
            loss = reconstruction + model.config.beta * kl
            if pull:
                loss = loss + pull * (0.5 * (z - mean) ** 2 / variance).mean(dim=1)
            loss = loss.sum()  # summed over windows: each window's z gets its own window's gradient
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            if limit is not None:
                with th.no_grad():
                    z.copy_(th.maximum(th.minimum(z, limit), -limit))
    finally:
        for p in frozen:
            p.requires_grad_(True)
    return z.detach()


def _reconstruction(
    model: SkillModel,
    states: th.Tensor,
    actions: th.Tensor,
    z: th.Tensor,
    log_std: th.Tensor,
    samples: int,
    generator: th.Generator,
) -> th.Tensor:
    """Half of each window's executed-action error, at z or averaged over draws around it."""
    if not samples:
        return 0.5 * executed_action_error(model, states, actions, z)
    noise = th.randn((samples, *z.shape), generator=generator)
    draws = (z[None] + log_std.exp()[None] * noise).reshape(-1, z.shape[1])
    errors = 0.5 * executed_action_error(model, states.repeat(samples, 1, 1), actions.repeat(samples, 1, 1), draws)
    return errors.reshape(samples, -1).mean(dim=0)


def executed_action_error(model: SkillModel, states: th.Tensor, actions: th.Tensor, z: th.Tensor) -> th.Tensor:
    """Each window's mean squared error of the executed actions tanh(decoder(s_t, z)) on its recorded
    (normalised) states, shape (B,)."""
    executed = th.tanh(model.decoder(states[:, : model.config.horizon], z))
    return ((executed - actions) ** 2).mean(dim=(1, 2))
