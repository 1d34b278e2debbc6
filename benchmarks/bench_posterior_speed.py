"""Time of one skill-model training step with each posterior network and prior, in the same process.

Usage: python benchmarks/bench_posterior_speed.py [--steps 60] [--batch-size 128] [--threads 1] [--prior-components 7 ...]

Each posterior with SPiRL's one-Gaussian prior, then the MLP posterior with each mixture of
``--prior-components`` K > 1 (the extraction default's 7); ratios against the LSTM's step.

The kitchen's sizes (59-entry state, 9 actions, H = 10, z in R^10, hidden 128, the decoder on the
30 joint positions), random windows, RAdam: forward, backward and update of the whole model, so the
ratio is what the posterior costs an extraction step (the extraction adds its window sampling).
"""

from __future__ import annotations

import argparse
import time

import torch as th

from sb3_skip.envs.kitchen import ACTION_DIM, OBS_DIM, POSITION_OBS_INDICES
from sb3_skip.skills import SkillModel, SkillModelConfig
from sb3_skip.skills.config import POSTERIORS


def step_ms(posterior: str, steps: int, batch_size: int, prior_components: int = 1) -> float:
    """Mean milliseconds of one training step, after 10 warm-up steps."""
    th.manual_seed(0)
    config = SkillModelConfig(
        obs_dim=OBS_DIM,
        action_dim=ACTION_DIM,
        decoder_state=POSITION_OBS_INDICES,
        posterior=posterior,
        prior_components=prior_components,
    )
    model = SkillModel(config)
    optimizer = th.optim.RAdam(model.parameters(), lr=1e-3)
    states = th.randn(batch_size, config.horizon + 1, OBS_DIM)
    actions = th.rand(batch_size, config.horizon, ACTION_DIM) * 2 - 1
    for i in range(steps + 10):
        if i == 10:
            start = time.perf_counter()
        loss = model.window_loss(model.losses(states, actions)).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return (time.perf_counter() - start) / steps * 1000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--batch-size", type=int, default=128)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--prior-components", type=int, nargs="+", default=[7], help="mixtures to time with the MLP posterior")
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    times = {(p, 1): step_ms(p, args.steps, args.batch_size) for p in POSTERIORS}
    times.update({("mlp", k): step_ms("mlp", args.steps, args.batch_size, k) for k in args.prior_components if k > 1})
    print(f"one training step, batch {args.batch_size}, {args.threads} torch thread(s), mean of {args.steps}:")
    for (posterior, components), ms in times.items():
        prior = "one Gaussian" if components == 1 else f"a mixture of {components}"
        print(f"  {posterior:>5}, {prior:<15}: {ms:6.1f} ms  ({ms / times['lstm', 1]:.2f} x the LSTM's)")


if __name__ == "__main__":
    main()
