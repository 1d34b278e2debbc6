"""Which subtasks does the learned prior do next, from where a demonstration of one subtask ends?

Usage: python experiments/prior_after_subtask.py [--skills SKILLS.pt] [--after microwave] [--episodes 30] [--steps 100]
       [--prior-std-scale 1.0] [--action-noise 0.05]

For each episode, a fresh scripted demonstration of ``--after`` (the dataset's action noise, ``--action-noise``; seeds 5000 + i)
is run to its end (the arm let go and backed off); from that state, skills sampled from the learned
prior run for ``--steps`` env steps (no RL). Printed: how many episodes did each other subtask. A
task's second subtask can only be learned if exploration from there meets it (task mk: the kettle
after the microwave).
"""

from __future__ import annotations

import argparse
import os
from collections import Counter

os.environ.setdefault("MUJOCO_GL", "egl")

import torch as th  # noqa: E402

from sb3_skip.common.arguments import add_action_noise_argument  # noqa: E402
from sb3_skip.data.collect import DEMO_ACTION_NOISE  # noqa: E402
from sb3_skip.envs.kitchen import SUBTASKS, KitchenTaskEnv  # noqa: E402
from sb3_skip.experts import rollout_expert  # noqa: E402
from sb3_skip.skills import SkillCheckpoint  # noqa: E402
from sb3_skip.skills.defaults import default_skills_path  # noqa: E402
from sb3_skip.skills.execution import SkillDecoder, rollout_prior_skills  # noqa: E402


def subtasks_after(
    decoder: SkillDecoder,
    env: KitchenTaskEnv,
    after: str,
    seed: int,
    steps: int,
    prior_std_scale: float = 1.0,
    action_noise: float = DEMO_ACTION_NOISE,
) -> set[str]:
    """The subtasks that prior-sampled skills complete from the end of a demonstration of ``after``."""
    demo = rollout_expert(env, [after], seed, action_noise=action_noise)
    if after not in demo.subtasks_completed:
        raise RuntimeError(f"The demonstration of {after!r} with seed {seed} failed; pick other seeds.")
    end = {"qpos": demo.qpos[-1], "qvel": demo.qvel[-1]}
    return set(
        rollout_prior_skills(
            env, decoder, seed, max_steps=steps, reset_options=end, prior_std_scale=prior_std_scale
        ).subtasks_completed
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--skills", default=None, help="skill checkpoint (default: the embedded one)")
    parser.add_argument("--after", default="microwave", choices=SUBTASKS)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--steps", type=int, default=100, help="env steps of prior skills per episode")
    parser.add_argument("--prior-std-scale", type=float, default=1.0, help="the prior's std times this (PriorSAC's)")
    add_action_noise_argument(parser, DEMO_ACTION_NOISE)
    args = parser.parse_args()
    if not args.prior_std_scale > 0:  # also refuses nan
        parser.error(f"--prior-std-scale must be > 0, got {args.prior_std_scale}")
    th.set_num_threads(1)
    decoder = SkillDecoder(SkillCheckpoint.load(args.skills or default_skills_path()))
    env = KitchenTaskEnv(SUBTASKS)
    counts: Counter[str] = Counter()
    for i in range(args.episodes):
        counts.update(subtasks_after(decoder, env, args.after, 5000 + i, args.steps, args.prior_std_scale, args.action_noise))
    scale = f" (the prior's std x{args.prior_std_scale:g})" if args.prior_std_scale != 1.0 else ""
    print(f"{args.episodes} episodes of {args.steps} prior steps{scale} from the end of a {args.after} demonstration:")
    for subtask in SUBTASKS:
        if subtask != args.after:
            print(f"  {subtask:<14} {counts[subtask]:>3} episodes")


if __name__ == "__main__":
    main()
