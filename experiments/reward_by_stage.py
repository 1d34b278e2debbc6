"""The learned reward of a preference run by stage transition: does finishing the task pay?

Usage:
  python experiments/reward_by_stage.py PREF_DIR [PREF_DIR ...]

PREF_DIR is a run's preference folder (``preferences.db``, ``reward_model.pt``). Every segment the
teacher was asked about is scored with the run's final reward model, one skill transition at a
time, and the transitions are grouped by the ordered subtasks completed before and after them:
``0 -> 0`` idle before the first subtask, ``0 -> 1`` the first subtask's completion, ``1 -> 1`` idle
after it, and so on. Two numbers per group: the ensemble mean (what the preferences sum over) and
the RL reward, that plus the model's ``reward_offset``. The kitchen episode terminates when the
last subtask completes, so if the RL reward of idling after the second-to-last subtask is above 0,
completing the last one forfeits it every step until the time limit.

Then the labels by the furthest stage either segment of a pair reaches: how many pairs, and the share
answered "equal" (a pair of segments that both stay before a subtask ties unless one moves its joints).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.preferences.reward_model import RewardEnsemble


def rewards_by_stage(pref_dir: Path) -> tuple[dict[tuple[int, int], np.ndarray], float, int]:
    """Ensemble-mean rewards of the queried segments' transitions by (stage before, stage after).

    :return: the groups, the model's reward offset and the number of distinct segments
    """
    for name in ("preferences.db", "reward_model.pt"):
        if not (pref_dir / name).is_file():
            raise SystemExit(f"{pref_dir} has no {name}: pass a run's preference folder (logs/preferences/sac_ENV_seedS).")
    model = RewardEnsemble.load(pref_dir / "reward_model.pt")
    segments = {}
    for query in PreferenceStore(pref_dir / "preferences.db").answered_queries():
        for segment in (query.seg0, query.seg1):
            segments[segment.key] = segment
    groups: dict[tuple[int, int], list[float]] = {}
    for segment in segments.values():
        rewards = model.predict(segment.obs, segment.skills)
        for t, reward in enumerate(rewards):
            groups.setdefault((int(segment.stages[t]), int(segment.stages[t + 1])), []).append(float(reward))
    return {k: np.asarray(v) for k, v in sorted(groups.items())}, model.reward_offset, len(segments)


def ties_by_stage(pref_dir: Path) -> dict[int, tuple[int, float]]:
    """Per furthest stage reached by either segment of a labelled pair: the pairs and their share of "equal"."""
    pairs: dict[int, list[bool]] = {}
    for query in PreferenceStore(pref_dir / "preferences.db").answered_queries():
        furthest = int(max(query.seg0.stages.max(), query.seg1.stages.max()))
        pairs.setdefault(furthest, []).append(query.label == 0.5)
    return {stage: (len(equal), float(np.mean(equal))) for stage, equal in sorted(pairs.items())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("pref_dirs", nargs="+", type=Path, help="preference folders of runs")
    args = parser.parse_args()
    for pref_dir in args.pref_dirs:
        groups, offset, n_segments = rewards_by_stage(pref_dir)
        print(f"{pref_dir}: {n_segments} labelled segments, reward_offset {offset:+.2f}")
        print(f"  {'stages':<8} {'transitions':>11} {'mean':>7} {'10th':>7} {'90th':>7} {'RL reward (mean)':>17}")
        for (before, after), values in groups.items():
            p10, p90 = np.percentile(values, [10, 90])
            print(
                f"  {before} -> {after:<3} {len(values):>11} {values.mean():>+7.2f} {p10:>+7.2f} {p90:>+7.2f} "
                f"{values.mean() + offset:>+17.2f}"
            )
        print(f"  {'furthest stage of a pair':<25} {'pairs':>6} {'equal':>7}")
        for stage, (count, equal) in ties_by_stage(pref_dir).items():
            print(f"  {stage:<25} {count:>6} {equal:>7.0%}")


if __name__ == "__main__":
    main()
