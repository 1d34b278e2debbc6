"""Does the prior's single Gaussian at the start state keep prior rollouts from doing a task's first subtask?

Usage: python experiments/prior_modes.py SKILLS.pt --dataset data/kitchen-smooth-v1 [--task k]
       [--episodes 200] [--seed 3000] [--first-skills 1]

Every demonstration starts from (nearly) the same kitchen state and does one of seven subtasks
first, so the posterior skills of the demonstrations' first windows form up to seven groups. The
learned prior p(z | s_0) of SPiRL is one diagonal Gaussian, fitted by KL(q || p), which covers
all the groups at once (``--prior-components K`` extracts a mixture of K instead). Two
measurements of what a checkpoint's prior does:

1. **Where the prior's samples lie.** One prior sample per episode's start state: which group's
   centroid it is nearest to, and whether it lies inside that group (no further from the centroid
   than 90% of the group's own skills), in z divided by the per-dim std of all first skills.
2. **Task rollouts** (no RL, the task's horizon, the same episode seeds) three ways: the prior's
   skills throughout (as ``prior_rollouts.py``); the first ``--first-skills`` skills taken from a
   random demonstration whose first subtask is the task's first, then the prior's; and the first
   skills from a random demonstration of any first subtask, then the prior's. The last is what a
   prior with one mode per group, weighted as the data is, would start with.
"""

from __future__ import annotations

import argparse
import os
from collections import defaultdict

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

from sb3_skip.benchmark import fidelity  # noqa: E402
from sb3_skip.data.dataset import load_offline_dataset  # noqa: E402
from sb3_skip.envs.kitchen import TASKS, KitchenTaskEnv, validate_subtasks  # noqa: E402
from sb3_skip.skills import SkillCheckpoint  # noqa: E402
from sb3_skip.skills.execution import SkillDecoder, rollout_prior_skills  # noqa: E402


def first_window_skills(decoder: SkillDecoder, dataset_path: str, skills: int) -> dict[str, np.ndarray]:
    """Posterior means of each expert demonstration's first ``skills`` windows, grouped by its first subtask.

    :return: first subtask -> array (demonstrations, skills, latent)
    """
    groups: dict[str, list[np.ndarray]] = defaultdict(list)
    for demo in load_offline_dataset(dataset_path).select("expert"):
        if demo.subtasks_attempted and len(demo.actions) >= skills * decoder.horizon:
            starts = [k * decoder.horizon for k in range(skills)]
            groups[demo.subtasks_attempted[0]].append(fidelity.posterior_means(decoder, demo, starts))
    return {subtask: np.stack(zs) for subtask, zs in sorted(groups.items())}


def rms(x: np.ndarray) -> np.ndarray:
    """Root mean square over the last axis."""
    return np.sqrt(np.mean(x**2, axis=-1))


def print_modes(decoder: SkillDecoder, groups: dict[str, np.ndarray], seeds: range) -> None:
    """Measurement 1: where prior samples at the start states lie among the groups of first skills.

    Distances are RMS over the latent dims of z divided by the per-dim std of all demonstrations'
    first skills (a scale of the data, not of the prior, so that priors compare). A sample is
    inside a group when it is no further from the group's centroid than 90% of the group's own skills.
    """
    every = np.concatenate([zs[:, 0] for zs in groups.values()])
    scale = every.std(axis=0)
    names = list(groups)
    centroids = np.stack([groups[s][:, 0].mean(axis=0) for s in names])
    radius = [np.quantile(rms((groups[s][:, 0] - centroids[i]) / scale), 0.9) for i, s in enumerate(names)]
    env, rng = KitchenTaskEnv(), np.random.default_rng(seeds[0])
    samples = np.stack([decoder.sample_prior(env.reset(seed=seed)[0], rng) for seed in seeds])
    distance = rms((samples[:, None] - centroids[None]) / scale)
    nearest = distance.argmin(axis=1)
    print(f"{'first subtask':<15} {'demos':>5} {'radius (90th)':>13} {'prior samples nearest':>22} {'of them inside':>15}")
    for i, s in enumerate(names):
        near = nearest == i
        inside = int(np.sum(distance[near, i] <= radius[i]))
        print(f"{s:<15} {len(groups[s]):>5} {radius[i]:>13.2f} {int(near.sum()):>22} {inside:>15}")
    print(f"({len(samples)} prior samples, one per start state; distances in units of the first skills' per-dim std)")


def print_rollouts(decoder: SkillDecoder, task: str, groups: dict[str, np.ndarray], seeds: range) -> None:
    """Measurement 2: the task's rollouts with the prior's first skills, then with demonstrations'."""
    subtasks = validate_subtasks(TASKS[task].subtasks)
    env = KitchenTaskEnv(subtasks)
    every = np.concatenate(list(groups.values()))
    ways = {
        "the prior's skills throughout": None,
        f"first skills of a demonstration that starts with the {subtasks[0]}": groups[subtasks[0]],
        "first skills of a demonstration of any first subtask": every,
    }
    for name, pool in ways.items():
        done = dict.fromkeys(subtasks, 0)
        ordered = []
        for seed in seeds:
            first = () if pool is None else pool[np.random.default_rng([seed, 1]).integers(len(pool))]
            result = rollout_prior_skills(env, decoder, seed, max_steps=TASKS[task].horizon, first_skills=first)
            ordered.append(result.ordered_completed)
            for s in result.subtasks_completed:
                if s in done:
                    done[s] += 1
        counts = ", ".join(f"{s} {n}" for s, n in done.items())
        print(f"{name}: {counts}; ordered subtasks per episode {np.mean(ordered):.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("skills", help="a skill checkpoint")
    parser.add_argument("--dataset", required=True, help="the dataset the skills were extracted from")
    parser.add_argument("--task", default="k", choices=sorted(TASKS))
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=3000, help="first episode seed (bench_fidelity.py's are 2000-2049)")
    parser.add_argument("--first-skills", type=int, default=1, help="demonstration skills executed before the prior's")
    args = parser.parse_args()
    if args.episodes < 1 or args.first_skills < 1:
        parser.error(f"--episodes and --first-skills must be >= 1, got {args.episodes} and {args.first_skills}.")
    th.set_num_threads(1)
    decoder = SkillDecoder(SkillCheckpoint.load(args.skills))
    groups = first_window_skills(decoder, args.dataset, args.first_skills)
    first = TASKS[args.task].subtasks[0]
    if first not in groups:
        parser.error(f"The dataset has no expert demonstration that starts with the {first}.")
    seeds = range(args.seed, args.seed + args.episodes)
    print(
        f"{args.skills}, task {args.task}, {args.episodes} episodes (seeds {seeds[0]}-{seeds[-1]}), {args.first_skills} first skill(s)"
    )
    print_modes(decoder, groups, seeds)
    print_rollouts(decoder, args.task, groups, seeds)


if __name__ == "__main__":
    main()
