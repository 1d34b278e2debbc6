"""How to start PriorSAC's actor (one Gaussian) beside a mixture prior: two fits, compared.

Usage: python experiments/actor_fit.py SKILLS.pt --dataset data/kitchen-smooth-v1 [--steps 2000]
       [--prior-std-scale 2.0] [--seed 0]

With a mixture prior the actor cannot start as a copy of the prior; it takes the prior's hidden
layers and a fresh output layer, fitted before RL on states of the dataset (every 10th, expert and
random alike), batch 256, the actor's optimiser (Adam 3e-4):

- ``moments`` (:meth:`~sb3_skip.algos.PriorSAC.moments_fit_loss`, what ``fit_actor_to_prior`` does): the analytic KL from
  the mixture's moment-matched Gaussian to the actor, a regression;
- ``mode``: D itself, KL(pi || p) estimated at the actor's draw (mode-seeking).

Printed at a few steps: the divergence D that RL then starts from (uncapped, mean and median over a
batch), which the target divergence (5 nats in ``sac.yml``) is measured against.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

from sb3_skip.algos import PriorSAC  # noqa: E402
from sb3_skip.data.dataset import load_offline_dataset  # noqa: E402
from sb3_skip.envs.kitchen import KitchenTaskEnv  # noqa: E402
from sb3_skip.skills import SkillCheckpoint  # noqa: E402
from sb3_skip.wrappers import SkillEnv  # noqa: E402

REPORT_AT = (250, 500, 1000, 2000, 4000, 8000)


def fit(model: PriorSAC, states: np.ndarray, how: str, steps: int, rng: np.random.Generator) -> None:
    """Fit the actor ``how`` for ``steps`` steps, printing D at :data:`REPORT_AT`."""
    start = time.perf_counter()
    for step in range(1, steps + 1):
        obs = th.as_tensor(states[rng.integers(len(states), size=256)])
        if how == "moments":
            loss = model.moments_fit_loss(obs)
        else:
            mean, log_std, _ = model.actor.get_action_dist_params(obs)
            draws = mean + log_std.exp() * th.randn_like(mean)
            loss = model.policy.divergence_between(
                mean, log_std, model.policy.prior(obs), np.inf, model.prior_std_floor, draws
            ).mean()
        model.actor.optimizer.zero_grad()
        loss.backward()
        model.actor.optimizer.step()
        if step in REPORT_AT or step == steps:
            with th.no_grad():
                d = model.policy.divergence(obs, np.inf, model.prior_std_floor)
            print(
                f"{how:8s} step {step:5d}: D {float(d.mean()):6.2f} (median {float(d.median()):5.2f}) "
                f"{time.perf_counter() - start:5.0f} s",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("skills", help="a skill checkpoint with a mixture prior (--prior-components K > 1)")
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--prior-std-scale", type=float, default=2.0, help="as PriorSAC's (sac.yml: 2.0)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    skills = SkillCheckpoint.load(args.skills)
    if skills.config.kind != "skills" or skills.config.prior_components < 2:
        parser.error(f"{args.skills} has no mixture prior; a one-Gaussian prior's actor starts as its copy.")
    th.set_num_threads(1)
    states = np.concatenate([e.observations[::10] for e in load_offline_dataset(args.dataset)]).astype(np.float32)
    for how in ("moments", "mode"):
        th.manual_seed(args.seed)
        env = SkillEnv(KitchenTaskEnv(("kettle",)), skills)
        model = PriorSAC("PriorSACPolicy", env, skills=skills, prior_std_scale=args.prior_std_scale, seed=args.seed)
        fit(model, states, how, args.steps, np.random.default_rng(args.seed))


if __name__ == "__main__":
    main()
