"""Prior rollouts (no RL) of one kitchen task, many episodes: the fidelity benchmark's part (c) alone.

Usage: python experiments/prior_rollouts.py SKILLS.pt [SKILLS.pt ...] [--task k] [--episodes 200] [--seed 3000]

``bench_fidelity.py`` rolls out 50 episodes per task from seed 2000 beside its demonstrations; a share
such as "the kettle in 10% of episodes" is then known only to about +-4 episodes. This runs
:func:`sb3_skip.benchmark.fidelity.prior_task_rollouts` alone, on as many episodes (and other seeds)
as asked, and prints per checkpoint how many episodes did each of the task's subtasks (any order),
the subtasks per episode done in the task's order (what the task reward counts) and the success rate.
"""

from __future__ import annotations

import argparse

from sb3_skip.benchmark import fidelity
from sb3_skip.envs.kitchen import TASKS
from sb3_skip.skills import SkillCheckpoint
from sb3_skip.skills.execution import SkillDecoder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("skills", nargs="+", help="skill checkpoints")
    parser.add_argument("--task", default="k", choices=sorted(TASKS))
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=3000, help="first episode seed (bench_fidelity.py's are 2000-2049)")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}.")
    print(f"task {args.task}: {args.episodes} episodes of prior skills, seeds {args.seed}-{args.seed + args.episodes - 1}")
    for path in args.skills:
        result = fidelity.prior_task_rollouts(SkillDecoder(SkillCheckpoint.load(path)), args.task, args.episodes, seed=args.seed)
        counts = ", ".join(f"{s} {n}" for s, n in result["episodes_completing_each_subtask"].items())
        ordered = f"ordered subtasks per episode {result['ordered_subtasks_per_episode']:.2f}, success {result['success']:.2f}"
        print(f"{path}: {counts or 'no subtask'}; {ordered}")


if __name__ == "__main__":
    main()
