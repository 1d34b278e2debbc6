"""How many nats a policy needs to pick a demonstration's skill: KL(q(z | window) || p(z | s_0)).

Usage:
  python experiments/prior_divergence.py NAME=SKILLS.pt [NAME=SKILLS.pt ...] [--demos 8] [--out FILE.txt]
      [--action-noise 0.05]

Prior-regularised SAC keeps its divergence from the learned prior near ``target_divergence``
(``zoo_configs/sac.yml``). A skill that does what a demonstration did lies about
KL(posterior || prior) nats from the prior, so that KL, measured on fresh scripted demonstrations
(seeds outside the dataset, as in ``bench_fidelity.py``), says how far the agent must be allowed to
move. A lower KL weight beta gives sharper posteriors and a broader prior relative to them, so the
same skill costs more nats. Per checkpoint and subtask: the median, mean and 90th percentile over
the demonstrations' windows of KL(q || p(z | s_0)) and of KL(q || N(0, I)) (summed over latent
dimensions), and the prior's mean standard deviation per latent dimension.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch as th

from sb3_skip.benchmark import fidelity
from sb3_skip.common.arguments import add_action_noise_argument
from sb3_skip.common.atomic import atomic_write_bytes
from sb3_skip.data.collect import DEMO_ACTION_NOISE
from sb3_skip.envs.episode import EpisodeRecord
from sb3_skip.envs.kitchen import SUBTASKS, KitchenTaskEnv
from sb3_skip.skills import SkillCheckpoint
from sb3_skip.skills.model import gaussian_kl


def window_divergences(checkpoint: SkillCheckpoint, demo: EpisodeRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per window of one demonstration: KL(q || prior), KL(q || N(0, I)) and the prior's std, (n,), (n,), (n, latent)."""
    horizon, model = checkpoint.config.horizon, checkpoint.model.eval()
    states, actions = fidelity.demo_windows(demo, fidelity.full_windows(demo, horizon), horizon)
    with th.no_grad():
        states = checkpoint.normalizer(states)
        mean_q, log_std_q = model.posterior(states[:, :horizon], actions)
        mean_p, log_std_p = model.prior(states[:, 0])
        to_prior = gaussian_kl(mean_q, log_std_q, mean_p, log_std_p).sum(dim=1)
        to_unit = gaussian_kl(mean_q, log_std_q, th.zeros_like(mean_q), th.zeros_like(log_std_q)).sum(dim=1)
    return to_prior.numpy(), to_unit.numpy(), log_std_p.exp().numpy()


def report(skills: dict[str, str], demos: dict[str, Sequence[EpisodeRecord]]) -> str:
    """The table of every checkpoint against every subtask's demonstrations."""
    lines = [f"{len(next(iter(demos.values())))} fresh demonstrations per subtask; KL in nats, summed over latent dimensions", ""]
    lines.append(
        f"{'skills':24s} {'subtask':15s} {'KL(q||prior) median / mean / 90th':>34s} {'KL(q||N(0,I)) mean':>19s}  prior std"
    )
    for name, path in skills.items():
        checkpoint = SkillCheckpoint.load(path)
        if checkpoint.config.kind != "skills":
            raise SystemExit(f"{path} is a {checkpoint.config.kind} checkpoint; this benchmark needs skills (a latent prior).")
        if checkpoint.config.prior_components > 1:
            raise SystemExit(f"{path} has a mixture prior; this benchmark reads a single Gaussian prior's std.")
        everything = []
        for subtask, episodes in demos.items():
            to_prior, to_unit, std = map(np.concatenate, zip(*(window_divergences(checkpoint, d) for d in episodes)))
            everything.append(to_prior)
            stds = " ".join(f"{s:.2f}" for s in std.reshape(-1, checkpoint.config.latent_dim).mean(axis=0))
            lines.append(
                f"{name:24s} {subtask:15s} {np.median(to_prior):10.2f} / {to_prior.mean():6.2f} / {np.quantile(to_prior, 0.9):6.2f}"
                f" {to_unit.mean():19.2f}  {stds}"
            )
        every = np.concatenate(everything)
        lines.append(f"{name:24s} {'all':15s} {np.median(every):10.2f} / {every.mean():6.2f} / {np.quantile(every, 0.9):6.2f}")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("skills", nargs="+", help="NAME=PATH of skill checkpoints")
    parser.add_argument("--demos", type=int, default=8, help="fresh demonstrations per subtask")
    parser.add_argument("--subtasks", nargs="+", default=list(SUBTASKS), help="subtasks to demonstrate")
    parser.add_argument("--out", type=Path, help="also write the table here")
    add_action_noise_argument(parser, DEMO_ACTION_NOISE)
    args = parser.parse_args()
    skills = {}
    for item in args.skills:
        name, sep, path = item.partition("=")
        if not sep or not Path(path).is_file():
            raise SystemExit(f"{item!r}: pass NAME=PATH with an existing skill checkpoint.")
        skills[name] = path
    env = KitchenTaskEnv(SUBTASKS)
    demos = {subtask: fidelity.fresh_demonstrations(env, subtask, args.demos, args.action_noise) for subtask in args.subtasks}
    table = report(skills, demos)
    print(table, end="")
    if args.out:
        atomic_write_bytes(table.encode(), args.out)


if __name__ == "__main__":
    main()
