"""How far ahead of a task's second subtask can the skills' replay start and still do it?

Usage: python experiments/chain_drift.py [--skills SKILLS.pt] [--demos 20]
       [--pairs "kettle,bottom burner" ...] [--action-noise 0.05] [--bin 2]

``chain_fidelity.py`` replays a two-subtask demonstration's second part from the first window boundary
after the first subtask is done. Here the same demonstrations (each ordered pair its own seeds) are
replayed from every window boundary between the two completions in turn
(:func:`sb3_skip.benchmark.fidelity.second_part_replays`), and the replays are grouped by how many
skills the demonstration still took to get the second subtask done. If replays that start a few
skills ahead of the second subtask do it and those that start far ahead do not, the skills' errors
compound over the path between the two subtasks; one skill's precision (``chain_fidelity.py``'s last
column) does not show that.
"""

from __future__ import annotations

import argparse
import os
from collections import defaultdict

os.environ.setdefault("MUJOCO_GL", "egl")

import torch as th  # noqa: E402

from sb3_skip.benchmark.fidelity import chained_demonstrations, second_part_replays  # noqa: E402
from sb3_skip.common.arguments import add_action_noise_argument, subtask_pair  # noqa: E402
from sb3_skip.data.collect import DEMO_ACTION_NOISE  # noqa: E402
from sb3_skip.envs.kitchen import SUBTASKS, KitchenTaskEnv  # noqa: E402
from sb3_skip.skills import SkillCheckpoint  # noqa: E402
from sb3_skip.skills.defaults import default_skills_path  # noqa: E402
from sb3_skip.skills.execution import SkillDecoder  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--skills", default=None, help="skill checkpoint (default: the embedded one)")
    parser.add_argument("--demos", type=int, default=20, help="demonstrations per pair")
    parser.add_argument("--pairs", nargs="+", type=subtask_pair, default=None, help="ordered pairs FIRST,SECOND")
    parser.add_argument("--bin", type=int, default=2, help="skills ahead per row of the table")
    add_action_noise_argument(parser, DEMO_ACTION_NOISE)
    args = parser.parse_args()
    pairs = args.pairs or [("kettle", "bottom burner")]
    if args.demos < 1 or args.bin < 1:
        parser.error(f"--demos and --bin must be >= 1, got {args.demos} and {args.bin}")
    th.set_num_threads(1)
    path = args.skills or str(default_skills_path())
    decoder = SkillDecoder(SkillCheckpoint.load(path))
    env = KitchenTaskEnv(SUBTASKS)
    print(f"{path}: {args.demos} two-subtask demonstrations per pair, action noise {args.action_noise}")
    for pair in pairs:
        rows: dict[int, list[bool]] = defaultdict(list)
        for demo in chained_demonstrations(env, pair, args.demos, args.action_noise):
            for ahead, done in second_part_replays(env, decoder, demo, pair):
                rows[(ahead - 1) // args.bin].append(done)
        print(f"{pair[0]} -> {pair[1]}: replays of the second part by skills ahead of its completion")
        print(f"{'skills ahead':>14}{'replays':>9}{'done':>7}{'share':>8}")
        for row in sorted(rows):
            done = rows[row]
            low, high = row * args.bin + 1, (row + 1) * args.bin
            print(f"{f'{low}-{high}':>14}{len(done):>9}{sum(done):>7}{sum(done) / len(done):>8.0%}", flush=True)


if __name__ == "__main__":
    main()
