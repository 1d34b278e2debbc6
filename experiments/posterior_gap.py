"""How much of the one-skill error is the posterior network's, and how much the decoder's?

Usage: python experiments/posterior_gap.py [--skills SKILLS.pt] [--demos 20] [--subtasks "light switch" ...]
       [--refine-steps 0 25 50 100 200] [--finetune-steps N --dataset DATA] [--training-windows N --dataset DATA]
       [--action-noise 0.05]

For fresh demonstrations of each subtask (the fidelity benchmark's, ``sb3_skip.benchmark.fidelity``),
each full window's skill z is found in several ways and executed for H steps from the window's
recorded start (one-skill fidelity): the posterior network's mean, and that mean refined by K
gradient steps on the window's own objective inside the skill box (``sb3_skip.skills.inference``).
Printed per subtask and K: the end-effector error's median / 90th percentile (cm), the executed-action
error on the window's recorded states (the objective itself) and the share of z entries at the box.

``--finetune-steps N``: first train the posterior network alone for N more steps on ``--dataset``
(the decoder and the prior frozen; the extraction's weighted objective, cosine from 1e-3), the
other way to close the gap: does more training of the network find the refined means?

``--training-windows N``: also the executed-action error on N windows of the dataset's expert
trajectories, which the model was trained on. A gap there too says the network underfits its own
training data; a gap only on fresh demonstrations, that it generalises worse than the decoder.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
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
from sb3_skip.skills.inference import executed_action_error, refined_posterior_means  # noqa: E402


def finetune_posterior(checkpoint: SkillCheckpoint, dataset: str, steps: int, seed: int = 0) -> None:
    """Train the checkpoint's posterior network alone for ``steps`` on ``dataset``, in place."""
    from sb3_skip.skills.classifier import trajectory_scores
    from sb3_skip.skills.config import ExtractionConfig
    from sb3_skip.skills.extraction import SkillExtractor

    model = checkpoint.model
    with tempfile.TemporaryDirectory() as folder:
        extractor = SkillExtractor(ExtractionConfig(dataset=dataset, out=os.path.join(folder, "s.pt"), seed=seed, progress=False))
        # The checkpoint's classifier weighs and samples the windows as its extraction did.
        extractor.classifier, extractor.classifier_normalizer = checkpoint.classifier, checkpoint.classifier_normalizer
        extractor._fit_skill_normalizer(
            trajectory_scores(checkpoint.classifier, extractor.sampler, checkpoint.classifier_normalizer)
        )
        frozen = list(model.decoder.parameters()) + list(model.prior.parameters())
        for p in frozen:
            p.requires_grad_(False)
        optimizer = th.optim.RAdam(model.posterior.parameters(), lr=1e-3)
        model.train()
        for step in range(steps):
            for group in optimizer.param_groups:
                group["lr"] = 0.5e-3 * (1 + math.cos(math.pi * step / steps))
            states, actions, weights, _ = extractor.sample_batch()
            terms = model.losses(checkpoint.normalizer(states), actions)
            loss = (weights * (terms["reconstruction"] + model.config.beta * terms["kl"])).sum() / weights.sum()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        for p in frozen:
            p.requires_grad_(True)
        model.eval()


def training_window_errors(checkpoint: SkillCheckpoint, dataset: str, windows: int, steps: list[int], seed: int = 0) -> None:
    """Print the executed-action error of the network's and the refined means on the dataset's expert windows."""
    from sb3_skip.data.dataset import load_offline_dataset
    from sb3_skip.skills.windows import WindowSampler

    model, horizon = checkpoint.model, checkpoint.config.horizon
    sampler = WindowSampler(load_offline_dataset(dataset).select("expert"), horizon)
    states, actions, _ = sampler.sample(windows, np.random.default_rng(seed))
    normalized = checkpoint.normalizer(states)
    print(f"\n{windows} windows of {dataset}'s expert trajectories (training data), executed-action error:")
    for k in steps:
        zs = refined_posterior_means(model, normalized, actions, k, bound=checkpoint.latent_scale)
        with th.no_grad():
            error = executed_action_error(model, normalized, actions, zs).mean()
        print(f"  K = {k:>3}: {float(error):.4f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--skills", default=None, help="skill checkpoint (default: the embedded default)")
    parser.add_argument("--demos", type=int, default=20)
    parser.add_argument("--subtasks", nargs="+", default=list(SUBTASKS), choices=SUBTASKS)
    parser.add_argument("--refine-steps", type=int, nargs="+", default=[0, 25, 50, 100, 200])
    parser.add_argument("--finetune-steps", type=int, default=0, help="train the posterior network alone first")
    parser.add_argument("--training-windows", type=int, default=0, help="also measure on this many training windows")
    parser.add_argument("--dataset", default=None, help="the skills' training data (for --finetune-steps, --training-windows)")
    add_action_noise_argument(parser, DEMO_ACTION_NOISE, help="the demonstrations' action noise")
    args = parser.parse_args()
    if (args.finetune_steps or args.training_windows) and not args.dataset:
        parser.error("--finetune-steps and --training-windows need --dataset (the skills' training data).")
    if min(args.refine_steps) < 0:
        parser.error("--refine-steps must be >= 0.")
    th.set_num_threads(1)
    path = args.skills or str(default_skills_path())
    checkpoint = SkillCheckpoint.load(path)
    start = time.perf_counter()
    if args.finetune_steps:
        finetune_posterior(checkpoint, args.dataset, args.finetune_steps)
    decoder = SkillDecoder(checkpoint)
    model, normalizer, box, horizon = checkpoint.model, checkpoint.normalizer, checkpoint.latent_scale, decoder.horizon
    env = KitchenTaskEnv(SUBTASKS)
    print(
        f"{path}"
        + (f", posterior network trained {args.finetune_steps} more steps on {args.dataset}" if args.finetune_steps else "")
    )
    print(f"{args.demos} fresh demonstrations per subtask, action noise {args.action_noise}")
    print("K: refinement steps (0: the network's mean); EE: one-skill end-effector error, cm, median / 90th;")
    print("action error: executed-action squared error on the recorded states; at box: share of z entries at the box\n")
    print(f"{'subtask':<15}{'K':>5}{'EE median / 90th':>20}{'action error':>14}{'at box':>8}")
    for subtask in args.subtasks:
        errors: dict[int, list[float]] = {k: [] for k in args.refine_steps}
        action_errors: dict[int, list[float]] = {k: [] for k in args.refine_steps}
        at_box: dict[int, list[float]] = {k: [] for k in args.refine_steps}
        for demo in fidelity.fresh_demonstrations(env, subtask, args.demos, action_noise=args.action_noise):
            starts = list(fidelity.full_windows(demo, horizon))
            states, actions = fidelity.demo_windows(demo, starts, horizon)
            normalized = normalizer(states)
            for k in args.refine_steps:
                zs = refined_posterior_means(model, normalized, actions, k, bound=box)  # K = 0: the network's mean
                with th.no_grad():
                    action_errors[k] += executed_action_error(model, normalized, actions, zs).tolist()
                at_box[k].append(float((zs.abs() >= th.as_tensor(box) - 1e-6).float().mean()))
                errors[k] += [fidelity.window_errors(env, decoder, demo, s, z)[0] for s, z in zip(starts, zs.numpy())]
        for k in args.refine_steps:
            e = 100 * np.asarray(errors[k])
            cell = f"{np.median(e):.2f} / {np.quantile(e, 0.9):.2f}"
            print(f"{subtask:<15}{k:>5}{cell:>20}{np.mean(action_errors[k]):>14.4f}{np.mean(at_box[k]):>8.3f}", flush=True)
    if args.training_windows:
        training_window_errors(checkpoint, args.dataset, args.training_windows, args.refine_steps)
    print(f"\n{time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
