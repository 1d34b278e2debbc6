"""What the extraction classifier gives the windows it never saw labelled: whole window vs actions only.

Usage:
  python benchmarks/bench_classifier.py --dataset DIR [--seeds 0 1 2] [--label-fraction 0.1] \
      [--steps 1000] [--out benchmarks/results/classifier.json]

For each labelling seed the simulated teacher labels the same trajectories for both inputs (the
extraction's defaults: 10%, 1,000 steps); each classifier then scores every third window of the
unlabelled trajectories. The table gives the trajectory accuracy (mean window probability > 0.5, the
acceptance metric), the mean weight of random and expert windows, the share of random windows
weighted above 0.5, and the share of all weight that falls on random windows (a random window
costs the skill model many times an expert window's reconstruction error, so a small share of
weight is a larger share of the loss).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch as th

from sb3_skip.data.dataset import load_offline_dataset
from sb3_skip.feedback import LABELS, TrajectoryLabelStore
from sb3_skip.feedback.teachers import SourceTeacher
from sb3_skip.skills.classifier import CLASSIFIER_INPUTS, WindowClassifier, train_classifier
from sb3_skip.skills.windows import StateNormalizer, WindowSampler


def labelled_episodes(dataset, sampler: WindowSampler, fraction: float, seed: int) -> dict[int, int]:
    """The simulated teacher's labels, ``{episode index in sampler: 1 / 0}``, as an extraction draws them."""
    with tempfile.TemporaryDirectory() as folder:
        store = TrajectoryLabelStore(Path(folder) / "labels.db")
        SourceTeacher().label_fraction(dataset, store, fraction, seed)
        given = store.labels()
    index = {episode_id: i for i, episode_id in enumerate(sampler.episode_ids)}
    return {index[e]: LABELS[label] for e, label in given.items()}


@th.no_grad()
def score_unlabelled(classifier: WindowClassifier, sampler: WindowSampler, normalizer: StateNormalizer, labels: dict) -> dict:
    expert, random, correct = [], [], []
    for episode in range(len(sampler)):
        if episode in labels:
            continue
        states, actions = sampler.episode_windows(episode, stride=3)
        w = classifier(normalizer(states), actions).numpy()
        is_expert = sampler.sources[episode] == "expert"
        (expert if is_expert else random).append(w)
        correct.append((w.mean() > 0.5) == is_expert)
    expert, random = np.concatenate(expert), np.concatenate(random)
    return {
        "trajectory_accuracy": float(np.mean(correct)),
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

    dataset = load_offline_dataset(args.dataset)
    sampler = WindowSampler(list(dataset), 10)
    normalizer = StateNormalizer.fit(sampler.observations.numpy())  # the extraction's classifier statistics
    rows = []
    for seed in args.seeds:
        labels = labelled_episodes(dataset, sampler, args.label_fraction, seed)
        for inputs in CLASSIFIER_INPUTS:
            th.manual_seed(seed)
            classifier = WindowClassifier(sampler.observations.shape[1], sampler.actions.shape[1], 10, inputs=inputs)
            start = time.perf_counter()
            train_classifier(classifier, sampler, normalizer, labels, args.steps, np.random.default_rng(seed))
            row = {"inputs": inputs, "seed": seed, "labels": len(labels), "train_seconds": time.perf_counter() - start}
            row.update(score_unlabelled(classifier, sampler, normalizer, labels))
            rows.append(row)
            print(f"seed {seed} {inputs:<8} ({len(labels)} labels, {row['train_seconds']:.0f} s): trajectory accuracy "
                  f"{row['trajectory_accuracy']:.4f}; random windows mean w {row['random_mean_weight']:.4f}, "
                  f"{row['random_share_above_half']:.2%} above 0.5; expert windows mean w {row['expert_mean_weight']:.4f}, "
                  f"{row['expert_share_below_half']:.2%} below 0.5; random share of all weight {row['random_share_of_weight']:.4f}",
                  flush=True)
    print("\nmean over seeds")
    keys = ("trajectory_accuracy", "random_mean_weight", "random_share_above_half", "expert_mean_weight", "random_share_of_weight")
    print(f"{'inputs':<8} " + " ".join(f"{k:>24}" for k in keys))
    for inputs in CLASSIFIER_INPUTS:
        chosen = [r for r in rows if r["inputs"] == inputs]
        print(f"{inputs:<8} " + " ".join(f"{np.mean([r[k] for r in chosen]):>24.4f}" for k in keys))
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
