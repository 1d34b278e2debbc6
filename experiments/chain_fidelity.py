"""Can the skills do a task's second subtask from where its first one ends?

Usage: python experiments/chain_fidelity.py [--skills SKILLS.pt] [--demos 20]
       [--pairs microwave,kettle "kettle,bottom burner" ...] [--action-noise 0.05]

The fidelity benchmark (``bench_fidelity.py``) replays one-subtask demonstrations from the kitchen's
start state; a task's second subtask starts from where its first ended. For each ordered pair
(default: the evaluation tasks' transitions), fresh scripted demonstrations of both subtasks (each pair
its own seeds, from 3,000,000; no dataset's) are replayed by the closed-loop decoder with their
posterior means (:func:`sb3_skip.benchmark.fidelity.chain_replay`). Printed per pair: replays from
the start state that complete both; replays of the second part, from the recorded state at the first
window boundary after the first subtask is done, that complete the second; one skill's end-effector
error on the second part's windows (median / 90th percentile, cm).
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

from sb3_skip.benchmark.fidelity import chain_replay, chain_seeds, chained_demonstrations, check_seeds_unused  # noqa: E402
from sb3_skip.common.arguments import add_action_noise_argument, subtask_pair  # noqa: E402
from sb3_skip.data.collect import DEMO_ACTION_NOISE  # noqa: E402
from sb3_skip.envs.kitchen import SUBTASKS, KitchenTaskEnv  # noqa: E402
from sb3_skip.skills import SkillCheckpoint  # noqa: E402
from sb3_skip.skills.defaults import default_skills_path  # noqa: E402
from sb3_skip.skills.execution import SkillDecoder  # noqa: E402

TASK_TRANSITIONS = ["microwave,kettle", "kettle,bottom burner", "bottom burner,slide cabinet"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--skills", default=None, help="skill checkpoint (default: the embedded one)")
    parser.add_argument("--demos", type=int, default=20, help="demonstrations per pair")
    parser.add_argument("--pairs", nargs="+", type=subtask_pair, default=None, help="ordered pairs FIRST,SECOND")
    parser.add_argument("--dataset", default=None, help="training dataset whose seeds the demonstrations must avoid")
    add_action_noise_argument(parser, DEMO_ACTION_NOISE)
    args = parser.parse_args()
    pairs = args.pairs or [subtask_pair(p) for p in TASK_TRANSITIONS]
    if args.demos < 1:
        parser.error(f"--demos must be >= 1, got {args.demos}")
    if args.dataset:
        from sb3_skip.data.dataset import load_offline_dataset

        used = [int(e.seed) for e in load_offline_dataset(args.dataset)]
        check_seeds_unused([seed for pair in pairs for seed in chain_seeds(pair, 4 * args.demos)], used)
    th.set_num_threads(1)
    path = args.skills or str(default_skills_path())
    decoder = SkillDecoder(SkillCheckpoint.load(path))
    env = KitchenTaskEnv(SUBTASKS)
    print(f"{path}: {args.demos} two-subtask demonstrations per pair, action noise {args.action_noise}")
    print(f"{'pair':<32}{'whole replay':>13}{'second part':>13}{'one skill, 2nd part, cm':>27}")
    for pair in pairs:
        replays = [chain_replay(env, decoder, d, pair) for d in chained_demonstrations(env, pair, args.demos, args.action_noise)]
        cm = np.concatenate([r.ee_error for r in replays]) * 100
        n = len(replays)
        print(
            f"{pair[0] + ' -> ' + pair[1]:<32}{sum(r.both for r in replays):>9}/{n:<3}{sum(r.second for r in replays):>9}/{n:<3}"
            f"{np.median(cm):>17.2f} / {np.quantile(cm, 0.9):.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
