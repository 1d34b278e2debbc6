"""Scripted-expert success rates: each single subtask and random 4-subtask demonstrations.

Usage: python benchmarks/bench_experts.py [--seeds 50] [--noise 0.1] [--workers 2] [--out FILE.json] [--unsmoothed]
       [--pace steady|brisk]

Every run starts from the kitchen's reset state with a random style (waypoint offsets, speeds,
pauses, staging points) and Gaussian action noise of the given sigma; a run succeeds when all of
its subtasks are completed. "median steps" is the demonstration's length (the recipe runs to its
end: let go, back off), "steps to complete" the step at which its last subtask became done.
How imitable the commands are, from the expert's noise-free arm commands (a[:7]): the share of
entries beyond 0.95 ("saturated") and of steps where some entry changes by more than 0.5 ("jumps").
``--unsmoothed`` runs the controller without its smoothing (the experts of datasets collected before
2026-12-16).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from sb3_skip.data.collect import DEMO_STEPS_PER_SUBTASK  # noqa: E402
from sb3_skip.envs import SUBTASKS, KitchenTaskEnv  # noqa: E402
from sb3_skip.experts import UNSMOOTHED_GAINS, rollout_expert, sample_subtask_sequence  # noqa: E402

_ENV = None


def run(job: tuple[str, int, float, bool, str]) -> dict:
    global _ENV
    kind, seed, noise, unsmoothed, pace = job
    if _ENV is None:
        _ENV = KitchenTaskEnv(SUBTASKS)
    if kind == "chain4":
        subtasks = sample_subtask_sequence(np.random.default_rng(10_000 + seed), lengths=(4,))
    else:
        subtasks = [kind]
    record, clean = rollout_expert(
        _ENV,
        subtasks,
        seed,
        action_noise=noise,
        max_steps=DEMO_STEPS_PER_SUBTASK * len(subtasks),
        return_clean_actions=True,
        gains=UNSMOOTHED_GAINS if unsmoothed else None,
        pace=pace,
    )
    arm = clean[:, :7]
    # The step at which the last subtask became done (the demonstration goes on to let go and back off).
    done = np.cumsum(record.rewards) >= len(subtasks)
    return {
        "kind": kind,
        "seed": seed,
        "subtasks": subtasks,
        "success": all(name in record.subtasks_completed for name in subtasks),
        "steps": len(record),
        "steps_to_complete": int(np.argmax(done)) + 1 if done.any() else None,
        "saturated": float(np.mean(np.abs(arm) > 0.95)),
        "jumps": float(np.mean(np.abs(np.diff(arm, axis=0)).max(axis=1) > 0.5)) if len(arm) > 1 else 0.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--noise", type=float, default=0.1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=None, help="write the per-run results as JSON")
    parser.add_argument("--unsmoothed", action="store_true", help="the controller without its smoothing")
    parser.add_argument(
        "--pace",
        default="steady",
        choices=("steady", "brisk", "brisk-full-descent"),
        help="the expert's pace (sb3-skip collect --pace)",
    )
    args = parser.parse_args()
    jobs = [(kind, seed, args.noise, args.unsmoothed, args.pace) for kind in (*SUBTASKS, "chain4") for seed in range(args.seeds)]
    start = time.perf_counter()
    with mp.get_context("fork").Pool(args.workers) as pool:
        results = pool.map(run, jobs, chunksize=1)
    elapsed = time.perf_counter() - start
    controller = "unsmoothed" if args.unsmoothed else "smoothed"
    print(
        f"scripted experts ({controller}, {args.pace} pace), {args.seeds} seeds each, action noise sigma {args.noise}, {elapsed:.0f} s"
    )
    print(
        f"{'demonstration':<30} {'success':>9} {'rate':>6} {'median steps':>13} {'median steps to complete':>25}"
        f" {'saturated':>10} {'jumps':>6}"
    )
    summary = {}
    for kind in (*SUBTASKS, "chain4"):
        rows = [r for r in results if r["kind"] == kind]
        wins = sum(r["success"] for r in rows)
        label = "random 4-subtask sequence" if kind == "chain4" else kind
        to_complete = [r["steps_to_complete"] for r in rows if r["steps_to_complete"] is not None]
        summary[kind] = {
            "success": wins,
            "runs": len(rows),
            "median_steps": float(np.median([r["steps"] for r in rows])),
            "median_steps_to_complete": float(np.median(to_complete)) if to_complete else None,
            "saturated": float(np.mean([r["saturated"] for r in rows])),
            "jumps": float(np.mean([r["jumps"] for r in rows])),
        }
        median_done = f"{summary[kind]['median_steps_to_complete']:.0f}" if to_complete else "-"
        print(
            f"{label:<30} {wins:>4}/{len(rows):<4} {wins / len(rows):>6.0%} {summary[kind]['median_steps']:>13.0f} {median_done:>25}"
            f" {summary[kind]['saturated']:>10.1%} {summary[kind]['jumps']:>6.1%}"
        )
    failed = [(r["kind"], r["seed"], r["subtasks"]) for r in results if not r["success"]]
    if failed:
        print("failed runs:", failed)
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"args": vars(args), "summary": summary, "runs": results}, f, indent=1)


if __name__ == "__main__":
    main()
