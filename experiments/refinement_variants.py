"""Refined posterior means against posterior replay: which refinement keeps both?

Usage: python experiments/refinement_variants.py [--skills SKILLS.pt] [--subtask "hinge cabinet"] [--demos 40]
       [--steps 100] [--variants network refined sampled pull-1e-4 pull-1e-3] [--action-noise 0.05]

For fresh demonstrations of one subtask (the fidelity benchmark's, ``sb3_skip.benchmark.fidelity``):
posterior replay from the start state (share completed) and one-skill end-effector error (median /
90th, cm), with each window's z from one variant of ``sb3_skip.skills.inference.refined_posterior_means``:

- ``network``: the posterior network's mean (what bench_fidelity.py executes by default);
- ``refined``: --steps Adam steps on the window's executed-action error (bench_fidelity.py --refine-steps);
- ``sampled``: the same on the error's mean over 8 draws of z from the posterior's own spread;
- ``pull-X``: ``refined`` plus X times a pull back toward the network's mean.
"""

from __future__ import annotations

import argparse
import os
import time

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
from sb3_skip.skills.inference import refined_posterior_means  # noqa: E402


def variant_settings(name: str, steps: int) -> dict:
    """Keyword arguments of ``refined_posterior_means`` for a variant's name."""
    if name == "network":
        return {"steps": 0}
    if name == "refined":
        return {"steps": steps}
    if name == "sampled":
        return {"steps": steps, "samples": 8}
    if name.startswith("pull-"):
        return {"steps": steps, "pull": float(name.removeprefix("pull-"))}
    raise ValueError(f"Unknown variant {name!r}: network, refined, sampled or pull-X.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--skills", default=None, help="skill checkpoint (default: the embedded default)")
    parser.add_argument("--subtask", default="hinge cabinet", choices=SUBTASKS)
    parser.add_argument("--demos", type=int, default=40)
    parser.add_argument("--steps", type=int, default=100, help="refinement steps of the refining variants")
    parser.add_argument("--variants", nargs="+", default=["network", "refined", "sampled", "pull-1e-4", "pull-1e-3"])
    add_action_noise_argument(parser, DEMO_ACTION_NOISE, help="the demonstrations' action noise")
    args = parser.parse_args()
    try:
        settings = {name: variant_settings(name, args.steps) for name in args.variants}
    except ValueError as error:
        parser.error(str(error))
    th.set_num_threads(1)
    path = args.skills or str(default_skills_path())
    decoder = SkillDecoder(SkillCheckpoint.load(path))
    model, normalizer, box, horizon = (
        decoder.model,
        decoder.checkpoint.normalizer,
        decoder.checkpoint.latent_scale,
        decoder.horizon,
    )
    env = KitchenTaskEnv(SUBTASKS)
    demos = fidelity.fresh_demonstrations(env, args.subtask, args.demos, action_noise=args.action_noise)
    start = time.perf_counter()
    print(f"{path}; {args.demos} fresh demonstrations of {args.subtask}, action noise {args.action_noise}\n")
    print(f"{'variant':<12}{'replay':>10}{'one skill, cm: median / 90th':>32}")

    def skills(demo, starts, kwargs):
        states, actions = fidelity.demo_windows(demo, starts, horizon)
        return refined_posterior_means(model, normalizer(states), actions, bound=box, **kwargs).numpy()

    for name, kwargs in settings.items():
        replayed, errors = 0, []
        for demo in demos:
            replay_starts = fidelity.replay_windows(demo, horizon)
            replayed += fidelity.replay_skills(env, decoder, demo, args.subtask, skills(demo, replay_starts, kwargs))
            one_starts = list(fidelity.full_windows(demo, horizon))
            zs = skills(demo, one_starts, kwargs)
            errors += [fidelity.window_errors(env, decoder, demo, s, z)[0] for s, z in zip(one_starts, zs)]
        e = 100 * np.asarray(errors)
        cell = f"{np.median(e):.2f} / {np.quantile(e, 0.9):.2f}"
        print(f"{name:<12}{f'{replayed}/{args.demos}':>10}{cell:>32}", flush=True)
    print(f"\n{time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
