"""What the extraction classifier gives the windows it never saw labelled: whole window vs actions only.

Usage:
  python benchmarks/bench_classifier.py --dataset DIR [--seeds 0 1 2] [--label-fraction 0.1] \
      [--steps 1000] [--out benchmarks/results/classifier.json]

For each seed this runs the first phase of ``sb3-skip extract --seed S --classifier-input I``
(the simulated teacher labels the same trajectories for both inputs: 10%; 1,000 classifier steps),
then scores every third window of the unlabelled trajectories. The table gives the extraction's
trajectory accuracy (mean window probability > 0.5, the acceptance metric), the mean weight of random and expert windows, the share of random windows
weighted above 0.5, and the share of all weight that falls on random windows (a random window
costs the skill model many times an expert window's reconstruction error, so a small share of
weight is a larger share of the loss).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import torch as th

from sb3_skip.skills import ExtractionConfig, SkillExtractor
from sb3_skip.skills.config import CLASSIFIER_INPUTS


@th.no_grad()
def window_weights_of_unlabelled(extractor: SkillExtractor) -> dict:
    """Weights of every third window of the trajectories the teacher did not label, by source."""
    sampler = extractor.sampler
    expert, random = [], []
    for episode in range(len(sampler)):
        if episode in extractor.labels:
            continue
        states, actions = sampler.episode_windows(episode, stride=3)
        (expert if sampler.sources[episode] == "expert" else random).append(extractor.window_weights(states, actions).numpy())
    expert, random = np.concatenate(expert), np.concatenate(random)
    return {
        "random_mean_weight": float(random.mean()),
        "random_share_above_half": float((random > 0.5).mean()),
        "expert_mean_weight": float(expert.mean()),
        "expert_share_below_half": float((expert < 0.5).mean()),
        "random_share_of_weight": float(random.sum() / (random.sum() + expert.sum())),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--label-fraction", type=float, default=0.1)
    parser.add_argument("--steps", type=int, default=1_000)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()

    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for seed in args.seeds:
            for inputs in CLASSIFIER_INPUTS:
                # The extraction's own first phase (labels, classifier, its accuracy), nothing after it.
                extractor = SkillExtractor(
                    ExtractionConfig(
                        dataset=args.dataset,
                        out=str(Path(folder) / f"{inputs}-{seed}.pt"),
                        seed=seed,
                        label_fraction=args.label_fraction,
                        classifier_steps=args.steps,
                        classifier_input=inputs,
                        progress=False,
                    )
                )
                extractor.train_classifier()
                row = {
                    "inputs": inputs,
                    "seed": seed,
                    "labels": sum(extractor.metrics["labels"].values()),
                    "trajectory_accuracy": extractor.metrics["classifier_accuracy_unlabelled"],
                }
                row.update(window_weights_of_unlabelled(extractor))
                rows.append(row)
                print(
                    f"seed {seed} {inputs:<8} ({row['labels']} labels): trajectory accuracy "
                    f"{row['trajectory_accuracy']:.4f}; random windows mean w {row['random_mean_weight']:.4f}, "
                    f"{row['random_share_above_half']:.2%} above 0.5; expert windows mean w {row['expert_mean_weight']:.4f}, "
                    f"{row['expert_share_below_half']:.2%} below 0.5; random share of all weight {row['random_share_of_weight']:.4f}",
                    flush=True,
                )
    print("\nmean over seeds")
    keys = (
        "trajectory_accuracy",
        "random_mean_weight",
        "random_share_above_half",
        "expert_mean_weight",
        "random_share_of_weight",
    )
    print(f"{'inputs':<8} " + " ".join(f"{k:>24}" for k in keys))
    for inputs in CLASSIFIER_INPUTS:
        chosen = [r for r in rows if r["inputs"] == inputs]
        print(f"{inputs:<8} " + " ".join(f"{np.mean([r[k] for r in chosen]):>24.4f}" for k in keys))
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
