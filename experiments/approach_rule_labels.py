"""A run's queries answered again with the scripted teacher's approach rule: how many ties it decides.

Usage:
  python experiments/approach_rule_labels.py TASK PREF_DIR [PREF_DIR ...] [--tolerance 0.02]

TASK is a task code (``kb``); PREF_DIR a run's preference folder (``preferences.db``). Each answered
query is answered again by SkiP's rules alone and with rule 4, the gripper's approach to the next
subtask's handle (``approach_tolerance``). By the furthest stage either segment of a pair reaches:
the pairs, the share SkiP's rules call equal, the share still equal with the approach rule, and
whether the approach rule ever changes a label that rules 1-3 decide (it must not: it only breaks ties).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.preferences.teachers import make_teacher


def approach_labels(task: str, pref_dir: Path, tolerance: float) -> dict[int, dict[str, float]]:
    """Per furthest stage: pairs, the share equal without and with the approach rule, and changed decisive labels."""
    if not (pref_dir / "preferences.db").is_file():
        raise SystemExit(f"{pref_dir} has no preferences.db: pass a run's preference folder (logs/preferences/sac_ENV_seedS).")
    paper = make_teacher("scripted", task)
    approach = make_teacher("scripted", task, approach_tolerance=tolerance)
    rows: dict[int, list[tuple[float, float]]] = {}
    for query in PreferenceStore(pref_dir / "preferences.db").answered_queries():
        furthest = int(max(query.seg0.stages.max(), query.seg1.stages.max()))
        pair = (query.seg0, query.seg1)
        rows.setdefault(furthest, []).append((paper.rational_label(*pair), approach.rational_label(*pair)))
    summary = {}
    for stage, labels in sorted(rows.items()):
        before, after = np.asarray(labels).T
        summary[stage] = {
            "pairs": len(labels),
            "equal": float(np.mean(before == 0.5)),
            "equal_with_approach": float(np.mean(after == 0.5)),
            "decisive_changed": int(np.sum((before != 0.5) & (before != after))),
        }
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("task", help="task code, e.g. kb")
    parser.add_argument("pref_dirs", nargs="+", type=Path, help="preference folders of runs")
    parser.add_argument("--tolerance", type=float, default=0.02, help="the approach rule's tie threshold, metres")
    args = parser.parse_args()
    for pref_dir in args.pref_dirs:
        print(f"{pref_dir} (approach tolerance {args.tolerance:g} m)")
        print(f"  {'furthest stage of a pair':<25} {'pairs':>6} {'equal':>7} {'with approach':>14} {'decisive changed':>17}")
        for stage, row in approach_labels(args.task, pref_dir, args.tolerance).items():
            print(
                f"  {stage:<25} {row['pairs']:>6} {row['equal']:>7.0%} {row['equal_with_approach']:>14.0%} "
                f"{row['decisive_changed']:>17}"
            )


if __name__ == "__main__":
    main()
