"""Count a run's training episodes by how many of its task's subtasks they did, per stretch of env steps.

Usage: python scripts/training_progress.py MONITOR_CSV [MONITOR_CSV ...] [--every 30000]

MONITOR_CSV is a run's ``0.monitor.csv`` (SB3's Monitor with the skill env's ``subtasks_completed``,
the ordered subtasks done). Per stretch of ``--every`` env steps: the episodes that ended in it and how
many of them did at least 1, 2 and 3 ordered subtasks. Where a second subtask appears only after the
first is learned, this shows whether the agent ever found it (exploration) or found it and lost it.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path


def progress(monitor_csv: Path, every: int) -> list[tuple[int, int, list[int]]]:
    """(stretch start in env steps, episodes, episodes with >= 1, 2, 3 ordered subtasks) per stretch."""
    with open(monitor_csv) as f:
        next(f)  # the Monitor's JSON header line
        rows = list(csv.DictReader(f))
    if rows and "subtasks_completed" not in rows[0]:
        raise SystemExit(f"{monitor_csv} has no subtasks_completed column: pass a kitchen run's 0.monitor.csv.")
    stretches: dict[int, list[int]] = {}
    steps = 0
    for row in rows:
        steps += int(row["l"])
        done = int(float(row["subtasks_completed"]))
        counts = stretches.setdefault((steps - 1) // every, [0, 0, 0, 0])
        counts[0] += 1
        for k in range(1, 4):
            counts[k] += done >= k
    return [(k * every, c[0], c[1:]) for k, c in sorted(stretches.items())]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("monitors", nargs="+", metavar="MONITOR_CSV")
    parser.add_argument("--every", type=int, default=30_000, help="env steps per stretch")
    args = parser.parse_args()
    for monitor in args.monitors:
        print(f"{monitor}: episodes, and of them with >= 1 / 2 / 3 ordered subtasks, per {args.every:,} env steps")
        for start, episodes, counts in progress(Path(monitor), args.every):
            print(f"  from {start // 1000:>4}k {episodes:>5}  " + " / ".join(f"{c:>4}" for c in counts))


if __name__ == "__main__":
    main()
