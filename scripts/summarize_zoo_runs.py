"""Print the evaluation curve of RL Zoo runs: success rate and mean return per evaluation.

Usage: python scripts/summarize_zoo_runs.py RUN_DIR [RUN_DIR ...]
(RUN_DIR is a zoo run folder such as logs/sac/KitchenMicrowave-v0_1 with its evaluations.npz.)
One skill step is 10 env steps; the table gives env steps.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="zoo run folders with evaluations.npz")
    for run in parser.parse_args().runs:
        data = np.load(Path(run) / "evaluations.npz")
        print(f"{run}: {len(data['timesteps'])} evaluations of {data['results'].shape[1]} episodes")
        print(f"{'env steps':>10} {'success':>8} {'mean return':>12}")
        successes = data["successes"] if "successes" in data and len(data["successes"]) else None
        for i, t in enumerate(data["timesteps"]):
            rate = f"{successes[i].mean():.0%}" if successes is not None else "n/a"
            print(f"{int(t) * 10:>10} {rate:>8} {data['results'][i].mean():>12.2f}")


if __name__ == "__main__":
    main()
