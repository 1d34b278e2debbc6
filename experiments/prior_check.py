"""Quick check of a skill prior alone (no RL): which subtasks it completes from the start state.

Usage: python experiments/prior_check.py SKILLS.pt [SKILLS.pt ...] [--episodes 20] [--steps 100]

Per checkpoint: ``--episodes`` episodes with a skill drawn from the learned prior every 10 steps,
then as many with the prior's mean, each ``--steps`` env steps long (tasks m and k: 100), in the
kitchen with every subtask counted (any order). Prints how often each subtask was completed.
"""

from __future__ import annotations

import argparse
import collections

import torch as th

from sb3_skip.envs import SUBTASKS, KitchenTaskEnv
from sb3_skip.skills import SkillCheckpoint
from sb3_skip.skills.execution import SkillDecoder, rollout_prior_skills


def check(path: str, env: KitchenTaskEnv, episodes: int, steps: int) -> None:
    """Print the subtasks completed by the prior of one checkpoint, sampled and mean."""
    decoder = SkillDecoder(SkillCheckpoint.load(path))
    for deterministic in (False, True):
        completed: collections.Counter[str] = collections.Counter()
        for seed in range(episodes):
            rollout = rollout_prior_skills(env, decoder, seed=1000 + seed, max_steps=steps, deterministic=deterministic)
            completed.update(rollout.subtasks_completed)
        kind = "mean" if deterministic else "sampled"
        print(f"{path} {kind}: {episodes} episodes of {steps} steps: completed {dict(completed)}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("skills", nargs="+", help="skill checkpoints")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per checkpoint and mode")
    parser.add_argument("--steps", type=int, default=100, help="env steps per episode")
    args = parser.parse_args()
    th.set_num_threads(1)
    env = KitchenTaskEnv(SUBTASKS)
    for path in args.skills:
        check(path, env, args.episodes, args.steps)


if __name__ == "__main__":
    main()
