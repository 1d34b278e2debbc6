"""Do the scripted demonstrations do each evaluation task within its horizon?

Usage: python experiments/demonstration_pace.py [--demos 20] [--seed 7000] [--pace steady|brisk] [--action-noise 0.05]

For each of the six tasks, fresh scripted demonstrations of the task's whole subtask list from the
fixed start state (a random style per seed, the dataset's action noise) are run without a time limit;
printed: the env step at which each subtask first counts (median and range over the demonstrations
that did it) and how many did the whole task within the task's horizon. Skills imitate the
demonstrations' pace, so a task whose demonstrations need longer than its horizon can be done only by
an agent faster than its data: from the step at which the agent's first subtask counts, the
remaining time must cover the demonstrations' time between that subtask and the next.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from sb3_skip.benchmark.fidelity import first_done_step  # noqa: E402
from sb3_skip.common.arguments import add_action_noise_argument  # noqa: E402
from sb3_skip.data.collect import DEMO_ACTION_NOISE  # noqa: E402
from sb3_skip.envs.kitchen import SUBTASKS, TASKS, KitchenTaskEnv  # noqa: E402
from sb3_skip.experts import rollout_expert  # noqa: E402


def task_pace(env: KitchenTaskEnv, code: str, demos: int, seed: int, action_noise: float, pace: str = "steady") -> str:
    """One line per subtask of a task: when it counts in the demonstrations, and the whole task's share in time."""
    task = TASKS[code]
    steps = []  # per demonstration: the step each subtask first counts (None if never)
    for i in range(demos):
        demo = rollout_expert(env, list(task.subtasks), seed + i, action_noise=action_noise, max_steps=600, pace=pace)
        done = [first_done_step(demo, name) if name in demo.subtasks_completed else None for name in task.subtasks]
        steps.append(done)
    lines = [f"{code} ({', '.join(task.subtasks)}; horizon {task.horizon} env steps), {demos} {pace} demonstrations:"]
    for k, name in enumerate(task.subtasks):
        at = [s[k] for s in steps if s[k] is not None]
        shown = f"median {np.median(at):.0f}, {min(at)}-{max(at)}" if at else "never"
        lines.append(f"  {name:<14} counts at env step {shown} ({len(at)} of {demos})")
    within = sum(all(s is not None and s <= task.horizon for s in done) for done in steps)
    lines.append(f"  the whole task within the horizon: {within} of {demos}")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demos", type=int, default=20)
    parser.add_argument(
        "--seed", type=int, default=7000, help="first demonstration seed (the dataset draws its seeds from a SeedSequence)"
    )
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument(
        "--pace", default="steady", choices=("steady", "brisk"), help="the expert's pace (sb3-skip collect --pace)"
    )
    add_action_noise_argument(parser, DEMO_ACTION_NOISE)
    args = parser.parse_args()
    env = KitchenTaskEnv(SUBTASKS)
    for code in args.tasks:
        print(task_pace(env, code, args.demos, args.seed, args.action_noise, args.pace), flush=True)


if __name__ == "__main__":
    main()
