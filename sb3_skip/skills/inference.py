"""Which skill z reproduces a window: the amortised posterior mean, refined by gradient steps.

The posterior network q(z | window) is amortised: one network guesses z for every window, and its
guess is not the z that the decoder reproduces the window best with. Measured on fresh
demonstrations with the embedded default skills (`docs/benchmarks.md`, "Refined posterior
means"), a few gradient steps on z alone, from the network's guess, lower the executed-action
error of the window on its recorded states by a quarter to a third and the one-skill end-effector
error's 90th percentile from 2.3 to 1.5 cm; training the posterior network further (with the
decoder and prior frozen) did not (0.0053 to 0.0052 on the light switch's windows). This is
semi-amortised inference (Kim et al., "Semi-Amortized Variational Autoencoders", ICML 2018): the
network's mean is the start, the window's own objective is descended from there.

The objective is the model's reconstruction term on the window: the squared error of the executed
action tanh(decoder(s_t, z)) on the window's recorded states, with the posterior's KL to N(0, I)
at the model's beta. It sees only what the posterior network sees (the window's states and
actions), not the simulator. z is kept inside the skill env's action box (``bound``, the
checkpoint's ``latent_scale``): a skill outside it is one no agent can choose.

Nothing here changes the skills: the decoder, the prior and the skill box are the checkpoint's.
Refined means measure what the decoder can do when asked well; the amortised means what the
posterior network asks. The fidelity benchmark reports either (``--refine-steps``).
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
) -> th.Tensor:
    """Posterior means of windows refined by ``steps`` Adam steps on each window's own objective.

    :param model: a skill model with a closed-loop decoder
    :param states: normalised states (B, H (+ 1), obs) of the windows
    :param actions: actions (B, H, act) of the windows
    :param steps: gradient steps (0: the amortised means)
    :param bound: per-dimension bound of |z| (the skill box); ``None``: unbounded
    :param lr: Adam's step size
    :return: z of shape (B, latent)
    """
    if steps < 0:
        raise ValueError(f"Refinement steps must be >= 0, got {steps}.")
    if model.config.decoder != "closed_loop":
        raise ValueError("Refined posterior means need a closed-loop decoder (it scores z on the window's states).")
    horizon = model.config.horizon
    states = states[:, :horizon]
    with th.no_grad():
        mean, log_std = model.posterior(states, actions)
    limit = None if bound is None else th.as_tensor(np.asarray(bound), dtype=mean.dtype)
    z = mean.clone() if limit is None else th.maximum(th.minimum(mean, limit), -limit)
    if steps == 0:
        return z
    frozen = [p for p in model.decoder.parameters() if p.requires_grad]
    for p in frozen:  # no weight gradients: only z moves
        p.requires_grad_(False)
    try:
        z.requires_grad_(True)
        optimizer = th.optim.Adam([z], lr=lr)
        variance = (2 * log_std).exp()
        for _ in range(steps):
            executed = th.tanh(model.decoder(states, z))
            # Summed over windows: each window's z gets its own window's gradient.
            reconstruction = 0.5 * ((executed - actions) ** 2).mean(dim=(1, 2))
            kl = 0.5 * (variance + z**2 - 1 - 2 * log_std).mean(dim=1)
            loss = (reconstruction + model.config.beta * kl).sum()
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
