"""Where does the one-skill error's tail come from? Window features of the tail against the rest.

Usage: python experiments/fidelity_tails.py [--skills SKILLS.pt] [--demos 8] [--subtasks kettle "light switch" ...]
       [--action-noise 0.05]

For fresh demonstrations of each subtask (the fidelity benchmark's, ``sb3_skip.benchmark.fidelity``),
every full window's one-skill end-effector error is set beside the window's features: how far the
demonstration's hand moved in it, the largest step-to-step change of an arm command, the share of
saturated arm commands (|a| > 0.95) and where in the demonstration the window lies. Printed: the mean
feature in the 90th-percentile tail of the error and in the rest, the error by distance moved, and
per subtask the first window's error (from the kitchen's reset state) against the other windows'.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

from sb3_skip.benchmark import fidelity  # noqa: E402
from sb3_skip.common.arguments import add_action_noise_argument  # noqa: E402
from sb3_skip.data.collect import DEMO_ACTION_NOISE  # noqa: E402
from sb3_skip.envs.kitchen import SUBTASKS, KitchenTaskEnv  # noqa: E402
from sb3_skip.skills import SkillCheckpoint  # noqa: E402
from sb3_skip.skills.defaults import default_skills_path  # noqa: E402
from sb3_skip.skills.execution import SkillDecoder  # noqa: E402


def window_rows(
    decoder: SkillDecoder, env: KitchenTaskEnv, subtask: str, demos: int, action_noise: float = DEMO_ACTION_NOISE
) -> list[tuple[float, ...]]:
    """(error, hand travel, largest command jump, saturated share, position in demo) per full window."""
    rows = []
    horizon = decoder.horizon
    for demo in fidelity.fresh_demonstrations(env, subtask, demos, action_noise):
        errors, _ = fidelity.one_skill_errors(env, decoder, demo)
        for i, start in enumerate(fidelity.full_windows(demo, horizon)):
            arm = demo.actions[start : start + horizon, :7]
            hand = fidelity.end_effector(env, demo.qpos[start + horizon]) - fidelity.end_effector(env, demo.qpos[start])
            rows.append(
                (
                    errors[i],
                    float(np.linalg.norm(hand)),
                    float(np.abs(np.diff(arm, axis=0)).max()),
                    float((np.abs(arm) > 0.95).mean()),
                    start / len(demo.actions),
                )
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--skills", default=None, help="skill checkpoint (default: the embedded one)")
    parser.add_argument("--demos", type=int, default=8, help="fresh demonstrations per subtask")
    parser.add_argument("--subtasks", nargs="+", default=["kettle", "light switch", "bottom burner", "microwave"])
    add_action_noise_argument(parser, DEMO_ACTION_NOISE)
    args = parser.parse_args()
    th.set_num_threads(1)
    decoder = SkillDecoder(SkillCheckpoint.load(args.skills or default_skills_path()))
    env = KitchenTaskEnv(SUBTASKS)
    per_subtask = {s: np.asarray(window_rows(decoder, env, s, args.demos, args.action_noise)) for s in args.subtasks}
    data = np.concatenate(list(per_subtask.values()))
    error, moved = data[:, 0], data[:, 1]
    print(f"{len(error)} windows; error median {100 * np.median(error):.2f} cm, 90th {100 * np.quantile(error, 0.9):.2f} cm")
    tail = error > np.quantile(error, 0.9)
    names = ("hand travel, cm", "largest arm command jump", "saturated arm commands", "position in demonstration")
    scales = (100.0, 1.0, 1.0, 1.0)
    for j, (name, scale) in enumerate(zip(names, scales), start=1):
        v = data[:, j] * scale
        print(
            f"{name:<28} tail {v[tail].mean():.3f}  rest {v[~tail].mean():.3f}  correlation with error {np.corrcoef(v, error)[0, 1]:+.2f}"
        )
    for low, high in ((0, 2), (2, 5), (5, 10), (10, 100)):
        m = (100 * moved >= low) & (100 * moved < high)
        if m.any():
            print(
                f"hand travel {low}-{high} cm: {m.sum()} windows, error median {100 * np.median(error[m]):.2f} cm, "
                f"90th {100 * np.quantile(error[m], 0.9):.2f} cm"
            )
    print("first window (from the reset state) against the others, cm:")
    for subtask, rows in per_subtask.items():
        first = rows[:, 4] == 0.0
        rest = rows[~first, 0]
        print(
            f"  {subtask:<14} first window median {100 * np.median(rows[first, 0]):5.2f}   "
            f"others median {100 * np.median(rest):.2f}, 90th {100 * np.quantile(rest, 0.9):.2f}"
        )


if __name__ == "__main__":
    main()
