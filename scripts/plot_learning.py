"""Learning curves of RL Zoo runs in skill space: task success against env steps, as PNG.

Usage:
  python scripts/plot_learning.py --runs "m skip=logs/sac/KitchenMicrowave-v0_1" "m oracle=..." \
      --out RUN_FOLDER/curves.png [--title TEXT] [--metric success|subtasks]

Each run folder (the zoo's logs/ALGO/ENV_N) gives two curves: the zoo's periodic evaluation
(`evaluations.npz`, deterministic policy; success = the task env's `is_success`) as a solid line,
and the training episodes' success over the last 50 episodes (the zoo's monitor CSVs; the
stochastic policy) as a dashed line. One skill step is 10 env steps. Runs whose label starts with the same word share a panel.
``--metric subtasks`` plots the task's subtasks per episode instead: the evaluations' return (the
true task reward counts the subtasks done in order) and the monitor's ``subtasks_completed``.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: Env steps per skill step.
H = 10


def eval_curve(run: Path, metric: str = "success") -> tuple[np.ndarray, np.ndarray] | None:
    """(env steps, success rate or subtasks per episode) of the zoo's evaluations, or None without any."""
    path = run / "evaluations.npz"
    if not path.is_file():
        return None
    data = np.load(path)
    key = "successes" if metric == "success" else "results"
    if key not in data or not len(data[key]):
        return None
    return data["timesteps"] * H, data[key].mean(axis=1)


def train_curve(run: Path, window: int = 50, metric: str = "success") -> tuple[np.ndarray, np.ndarray] | None:
    """(env steps, success or subtasks per episode over the last ``window`` training episodes) from the
    run's monitor CSVs.

    The zoo's Monitor wraps the task env below the skill wrapper, so its episode lengths are env steps.
    """
    lengths, values = [], []
    for path in sorted(run.glob("*.monitor.csv")):
        with open(path, newline="") as handle:
            next(handle)  # the JSON header line
            for row in csv.DictReader(handle):
                lengths.append(float(row["l"]))
                values.append(row["is_success"] == "True" if metric == "success" else float(row["subtasks_completed"]))
    if not lengths:
        return None
    steps = np.cumsum(lengths)
    rate = np.array([np.mean(values[max(0, i + 1 - window) : i + 1]) for i in range(len(values))])
    return steps, rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", nargs="+", required=True, help='"PANEL LABEL=RUN_DIR" entries')
    parser.add_argument("--out", required=True, help="PNG file to write")
    parser.add_argument("--title", default=None)
    parser.add_argument("--metric", choices=("success", "subtasks"), default="success", help="what the y axis shows")
    args = parser.parse_args()
    panels: dict[str, list[tuple[str, Path]]] = defaultdict(list)
    for entry in args.runs:
        label, _, folder = entry.partition("=")
        if not folder:
            parser.error(f"--runs entries look like 'PANEL LABEL=RUN_DIR', got {entry!r}")
        panel, _, name = label.partition(" ")
        run = Path(folder)
        if not run.is_dir():
            parser.error(f"{run} is not a run folder")
        panels[panel].append((name or panel, run))
    fig, axes = plt.subplots(1, len(panels), figsize=(max(6.5, 5.5 * len(panels)), 4), squeeze=False)
    for ax, (panel, runs) in zip(axes[0], panels.items()):
        for i, (name, run) in enumerate(runs):
            colour = f"C{i}"
            curve = eval_curve(run, metric=args.metric)
            if curve is not None:
                ax.plot(*curve, color=colour, marker="o", markersize=3, label=f"{name} (eval)")
            curve = train_curve(run, metric=args.metric)
            if curve is not None:
                ax.plot(*curve, color=colour, linestyle="--", alpha=0.7, label=f"{name} (training episodes)")
        ax.set_title(panel)
        ax.set_xlabel("env steps")
        ax.set_ylabel("task success" if args.metric == "success" else "subtasks per episode")
        if args.metric == "success":
            ax.set_ylim(-0.05, 1.05)
        else:
            ax.set_ylim(bottom=-0.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if args.title:
        fig.suptitle(args.title, fontsize=9)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
