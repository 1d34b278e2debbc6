"""Print the TensorBoard scalars of a run, one line per tag: ``tag: step:value step:value ...``.

Usage: python scripts/tb_scalars.py TB_DIR [--tags PREFIX ...] [--points N] [--env-steps-per-step K]

TB_DIR is a folder of event files (e.g. the zoo's ``-tb`` folder of one run, ``tb/KitchenMicrowave-v0/SAC_1``;
every event file below it is read). ``--points N`` prints N evenly spaced points of a tag (its first
and last among them; 0 or 1: all);
``--env-steps-per-step 10`` prints skill steps as env steps (SB3 logs agent steps).
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

from tensorboard.backend.event_processing.event_accumulator import SCALARS, EventAccumulator


def read_scalars(folder: str | Path) -> dict[str, list[tuple[int, float]]]:
    """Every scalar of every event file under ``folder``, by tag, sorted by step."""
    files = sorted(Path(folder).rglob("events.out.tfevents.*"))
    if not files:
        raise SystemExit(f"No TensorBoard event files under {folder}: pass the run's -tb folder (or a run below it).")
    scalars: dict[str, list[tuple[int, float]]] = defaultdict(list)
    for path in files:
        events = EventAccumulator(str(path), size_guidance={SCALARS: 0})
        events.Reload()
        for tag in events.Tags()[SCALARS]:
            scalars[tag] += [(e.step, e.value) for e in events.Scalars(tag)]
    return {tag: sorted(points) for tag, points in sorted(scalars.items())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder")
    parser.add_argument("--tags", nargs="+", default=None, help="tag prefixes to print (default: all)")
    parser.add_argument("--points", type=int, default=16, help="evenly spaced points per tag (0 or 1: all)")
    parser.add_argument("--env-steps-per-step", type=int, default=1, help="multiply steps by this (10: skill steps)")
    args = parser.parse_args()
    for tag, points in read_scalars(args.folder).items():
        if args.tags and not any(tag.startswith(prefix) for prefix in args.tags):
            continue
        if 1 < args.points < len(points):
            points = [points[round(i * (len(points) - 1) / (args.points - 1))] for i in range(args.points)]
        print(f"{tag}: " + " ".join(f"{step * args.env_steps_per_step}:{value:.4g}" for step, value in points))


if __name__ == "__main__":
    main()
