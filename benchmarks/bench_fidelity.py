"""Skill fidelity of extracted skills, checkpoints side by side (see sb3_skip.benchmark.fidelity).

Usage:
  python benchmarks/bench_fidelity.py --skills skip=skills.pt none=skills_none.pt oracle=skills_oracle.pt \
      [--demos 20] [--episodes 50] [--dataset data/kitchen-noisy-v0] [--action-noise X] [--workers 2] \
      [--skip-demos K] [--episode-seed S] [--refine-steps K] [--pace PACE] [--subtasks S ...] [--out fidelity.json] \
      [--merge EARLIER.json ...]

``--merge`` prints earlier ``--out`` files' checkpoints beside the new ones (demonstration seeds and
episode seeds are fixed, so a checkpoint's numbers do not depend on the invocation).

To choose among checkpoints by fidelity and then report the chosen one's fidelity without the
choice's bias, measure it on other demonstrations and episodes: ``--skip-demos`` leaves out each
subtask's first K demonstrations (those the choice saw), ``--episode-seed`` moves (c)'s episodes.

(a) and (b) execute each window's posterior mean: the posterior network's (the default), or with
``--refine-steps K`` that mean refined by K gradient steps on the window's own reconstruction
objective, inside the skill box (sb3_skip.skills.inference: what the decoder can do when asked well,
where the network's mean is what it is asked). Each checkpoint's column records its K, so files of
either kind merge.

For each of the seven subtasks, ``--demos`` fresh scripted demonstrations (seeds no collection
uses; checked against ``--dataset`` when given) with the dataset's action noise (its metadata's
``demo_action_noise``; ``--action-noise`` overrides it, and without ``--dataset`` it is 0.05), at the
pace of the dataset's expert (its metadata's ``expert_pace``; ``--pace`` overrides it; else steady):
(a) posterior replay from the start state: share of demonstrations whose subtask the replay completes;
(b) one skill from each recorded window start state: end-effector error and gripper-opening error
    at the window's end, median and 90th percentile, in cm; beside it, for reference, the expert's
    noise floor: the same error for the expert's own noise-free commands of each window.
(c) For each task (m, k, mk, kb, mkb, kbc), ``--episodes`` episodes of the task's horizon with
    skills sampled from the learned prior (no RL): subtasks per episode in the task's order (what
    the task reward counts) and how many episodes did each of its subtasks (any order).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

from sb3_skip.benchmark import fidelity  # noqa: E402
from sb3_skip.common.arguments import add_action_noise_argument  # noqa: E402
from sb3_skip.data.collect import DEMO_ACTION_NOISE  # noqa: E402
from sb3_skip.envs.kitchen import SUBTASKS, TASKS, KitchenTaskEnv  # noqa: E402
from sb3_skip.experts.motion import PACES  # noqa: E402
from sb3_skip.skills import SkillCheckpoint  # noqa: E402
from sb3_skip.skills.execution import SkillDecoder  # noqa: E402

#: The paper's six tasks, in the order of the tables.
TASK_CODES = ("m", "k", "mk", "kb", "mkb", "kbc")
#: First seed of (c)'s prior episodes unless --episode-seed says otherwise.
EPISODE_SEED = 2_000
_CACHE: dict = {}


def _decoder(path: str) -> SkillDecoder:
    if path not in _CACHE:
        _CACHE[path] = SkillDecoder(SkillCheckpoint.load(path))
    return _CACHE[path]


def _subtask_job(job: tuple[str, str, str, int, float, int, int, str]) -> dict:
    name, path, subtask, demos, noise, skip, refine_steps, pace = job
    th.set_num_threads(1)
    env = KitchenTaskEnv(SUBTASKS)
    demonstrations = fidelity.fresh_demonstrations(env, subtask, demos, action_noise=noise, skip=skip, pace=pace)
    result = fidelity.subtask_fidelity(_decoder(path), subtask, demonstrations, env, refine_steps)
    return {"name": name, **result.summary()}


def _floor_job(job: tuple[str, int, float, int, str]) -> dict:
    subtask, demos, noise, skip, pace = job
    by_demo = fidelity.noise_floor_errors(KitchenTaskEnv(SUBTASKS), subtask, demos, action_noise=noise, skip=skip, pace=pace)
    errors = np.concatenate(by_demo)
    return {
        "subtask": subtask,
        "ee_error_cm_median": float(100 * np.median(errors)),
        "ee_error_cm_median_interval": [100 * x for x in fidelity.median_interval(by_demo)],
        "ee_error_cm_p90": float(100 * np.quantile(errors, 0.9)),
    }


def _task_job(job: tuple[str, str, str, int, int]) -> dict:
    name, path, task, episodes, seed = job
    th.set_num_threads(1)
    return {"name": name, **fidelity.prior_task_rollouts(_decoder(path), task, episodes, seed=seed)}


def dataset_action_noise(path: str) -> float | None:
    """The action noise of the dataset's expert demonstrations as ``sb3-skip collect`` recorded it
    (``None`` if its metadata does not say)."""
    from sb3_skip.data.dataset import read_metadata

    noise = read_metadata(path).get("demo_action_noise")
    return None if noise is None else float(noise)


def dataset_pace(path: str) -> str:
    """The pace of the dataset's scripted expert as ``sb3-skip collect`` recorded it (datasets
    collected before the option existed are steady)."""
    from sb3_skip.data.dataset import read_metadata

    return str(read_metadata(path).get("expert_pace", "steady"))


def dataset_seeds(path: str) -> list[int]:
    from sb3_skip.data.dataset import load_offline_dataset

    return [int(e.seed) for e in load_offline_dataset(path)]


def evaluate_fidelity(
    skills: dict[str, str],
    demos: int,
    episodes: int,
    workers: int,
    action_noise: float = DEMO_ACTION_NOISE,
    skip_demos: int = 0,
    episode_seed: int = EPISODE_SEED,
    refine_steps: int = 0,
    pace: str = "steady",
    subtasks: list[str] | None = None,
) -> tuple[dict, dict]:
    """(a), (b) and (c) for each named checkpoint: ``{name: {"subtasks": {...}, "tasks": {...}}}``; and
    the expert's noise floor of (b) by subtask. ``action_noise``: the demonstrations' (the dataset's);
    ``skip_demos``: each subtask's first demonstrations left out; ``episode_seed``: (c)'s first seed;
    ``refine_steps``: gradient steps refining the posterior means of (a) and (b) (0: none); ``pace``: the
    demonstrating expert's; ``subtasks``: those (a) and (b) measure (default: all seven)."""
    subtasks = list(subtasks or SUBTASKS)
    subtask_jobs = [(n, p, s, demos, action_noise, skip_demos, refine_steps, pace) for n, p in skills.items() for s in subtasks]
    task_jobs = [(n, p, t, episodes, episode_seed) for n, p in skills.items() for t in TASK_CODES]
    floor_jobs = [(s, demos, action_noise, skip_demos, pace) for s in subtasks]
    with mp.get_context("fork").Pool(workers) as pool:
        floor = {row["subtask"]: row for row in pool.map(_floor_job, floor_jobs, chunksize=1)}
        subtask_rows = pool.map(_subtask_job, subtask_jobs, chunksize=1)
        task_rows = pool.map(_task_job, task_jobs, chunksize=1) if episodes else []
    results = {
        name: {"checkpoint": path, "refine_steps": refine_steps, "subtasks": {}, "tasks": {}} for name, path in skills.items()
    }
    for row in subtask_rows:
        results[row.pop("name")]["subtasks"][row["subtask"]] = row
    for row in task_rows:
        results[row.pop("name")]["tasks"][row["task"]] = row
    return results, floor


def print_fidelity(results: dict, floor: dict | None = None) -> None:
    """One table per measurement, checkpoints side by side (and the expert's noise floor of (b))."""
    names = list(results)
    # The subtasks every checkpoint was measured on (--subtasks may have narrowed them).
    measured = [s for s in SUBTASKS if all(s in r["subtasks"] for r in results.values())]
    refined = [f"{n} ({r['refine_steps']} steps)" for n, r in results.items() if r.get("refine_steps")]
    if refined:
        print(f"Posterior means refined on each window's objective for: {', '.join(refined)}; the others: the network's.\n")
    width = 19  # the widest cell: a three-subtask task of (c)
    head = "".join(f"{n:>{max(width, len(n) + 2)}}" for n in names)

    def row(label: str, cells: list[str]) -> None:
        print(f"{label:<16}" + "".join(f"{c:>{max(width, len(n) + 2)}}" for c, n in zip(cells, names)))

    print("(a) posterior replay from the start state: demonstrations whose subtask the replay completes")
    print(f"{'subtask':<16}{head}")
    for s in measured:
        row(s, [f"{r['subtasks'][s]['replay_completed']}/{r['subtasks'][s]['demonstrations']}" for r in results.values()])
    print("\n(b) one skill from each window's recorded start: end-effector error, cm, median / 90th percentile")
    print(f"{'subtask':<16}{head}" + (f"{'expert noise floor':>22}" if floor else ""))
    for s in measured:
        cells = "".join(
            f"{r['subtasks'][s]['ee_error_cm_median']:.2f} / {r['subtasks'][s]['ee_error_cm_p90']:.2f}".rjust(
                max(width, len(n) + 2)
            )
            for n, r in results.items()
        )
        reference = f"{floor[s]['ee_error_cm_median']:.2f} / {floor[s]['ee_error_cm_p90']:.2f}".rjust(22) if floor else ""
        print(f"{s:<16}{cells}{reference}")
    print("\n(b) the end-effector median's 90% interval, cm (bootstrap over demonstrations; '-': not recorded)")
    print(f"{'subtask':<16}{head}" + (f"{'expert noise floor':>22}" if floor else ""))

    def interval(result: dict) -> str:
        low_high = result.get("ee_error_cm_median_interval")
        return "-" if low_high is None else f"{low_high[0]:.2f} - {low_high[1]:.2f}"

    for s in measured:
        cells = "".join(interval(r["subtasks"][s]).rjust(max(width, len(n) + 2)) for n, r in results.items())
        print(f"{s:<16}{cells}" + (interval(floor[s]).rjust(22) if floor else ""))
    print("\n(b) gripper-opening error, cm, median / 90th percentile")
    print(f"{'subtask':<16}{head}")
    for s in measured:
        row(
            s,
            [
                f"{r['subtasks'][s]['grip_error_cm_median']:.2f} / {r['subtasks'][s]['grip_error_cm_p90']:.2f}"
                for r in results.values()
            ],
        )
    if any(r["tasks"] for r in results.values()):
        print("\n(c) prior rollouts (no RL): ordered subtasks per episode [episodes doing each subtask, any order]")
        print(f"{'task':<16}{head}")
        for t in TASK_CODES:
            cells = []
            for r in results.values():
                x = r["tasks"].get(t)
                cells.append(
                    "-"
                    if x is None
                    else f"{x['ordered_subtasks_per_episode']:.2f} "
                    + "["
                    + " ".join(str(v) for v in x["episodes_completing_each_subtask"].values())
                    + f"]/{x['episodes']}"
                )
            row(f"{t} ({', '.join(TASKS[t].subtasks)})"[:15], cells)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--skills", nargs="+", default=[], help="NAME=CHECKPOINT pairs")
    parser.add_argument("--merge", nargs="+", default=[], help="earlier --out files to report beside the new checkpoints")
    parser.add_argument("--demos", type=int, default=20, help="fresh demonstrations per subtask")
    parser.add_argument("--episodes", type=int, default=50, help="prior-rollout episodes per task (0: skip (c))")
    parser.add_argument("--dataset", default=None, help="training dataset whose seeds the demonstrations must avoid")
    add_action_noise_argument(
        parser, None, help="the demonstrations' action noise (default: --dataset's demo_action_noise, else DEMO_ACTION_NOISE)"
    )
    parser.add_argument(
        "--skip-demos",
        type=int,
        default=0,
        help="leave out each subtask's first K demonstrations (e.g. those a checkpoint was chosen on)",
    )
    parser.add_argument("--episode-seed", type=int, default=EPISODE_SEED, help="first seed of (c)'s prior episodes")
    parser.add_argument(
        "--refine-steps",
        type=int,
        default=0,
        help="refine each window's posterior mean by K gradient steps on its own objective (0: the network's mean)",
    )
    parser.add_argument(
        "--pace",
        choices=list(PACES),
        default=None,
        help="the demonstrating expert's pace (default: --dataset's expert_pace, else steady)",
    )
    parser.add_argument(
        "--subtasks",
        nargs="+",
        choices=list(SUBTASKS),
        default=None,
        metavar="SUBTASK",
        help="measure (a) and (b) on these subtasks only (default: all seven)",
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=None, help="JSON file for the results")
    args = parser.parse_args()
    if args.skip_demos < 0 or args.refine_steps < 0:
        parser.error(f"--skip-demos and --refine-steps must be >= 0, got {args.skip_demos} and {args.refine_steps}.")
    if args.demos < 1:
        parser.error(
            f"--demos must be >= 1, got {args.demos}; for the prior rollouts (c) alone use experiments/prior_rollouts.py."
        )
    if not args.skills and not args.merge:
        parser.error("give --skills NAME=CHECKPOINT ... and/or --merge FILE.json ...")
    skills = dict(pair.split("=", 1) for pair in args.skills)
    if args.action_noise is None:
        args.action_noise = dataset_action_noise(args.dataset) if args.dataset else DEMO_ACTION_NOISE
        if args.action_noise is None:
            parser.error(f"{args.dataset}'s metadata has no demo_action_noise: give --action-noise.")
    if args.pace is None:
        args.pace = dataset_pace(args.dataset) if args.dataset else "steady"
    earlier, floor = {}, None
    for path in args.merge:
        with open(path) as f:
            stored = json.load(f)
        # Files written before an option existed used what is now its default (--action-noise: 0.05).
        old = stored["args"]
        settings = (
            old["demos"],
            old["episodes"],
            old.get("action_noise", 0.05),
            old.get("skip_demos", 0),
            old.get("episode_seed", EPISODE_SEED),
            old.get("pace", "steady"),
        )
        if settings != (args.demos, args.episodes, args.action_noise, args.skip_demos, args.episode_seed, args.pace):
            parser.error(
                f"{path} used --demos {settings[0]} --episodes {settings[1]} --action-noise {settings[2]} "
                f"--skip-demos {settings[3]} --episode-seed {settings[4]} --pace {settings[5]}: "
                "merge only results of the same settings."
            )
        twice = sorted((set(earlier) | set(skills)) & set(stored["results"]))
        if twice:
            parser.error(f"{', '.join(twice)} would be reported twice: rename the new checkpoint.")
        earlier.update(stored["results"])
        floor = floor or stored.get("noise_floor")
    missing = [p for p in skills.values() if not os.path.isfile(p)]
    if missing:
        parser.error(f"no such checkpoint: {', '.join(missing)}")
    open_loop = [n for n, p in skills.items() if args.refine_steps and _decoder(p).open_loop]
    if open_loop:
        parser.error(f"--refine-steps needs closed-loop skills; {', '.join(open_loop)} decode open loop.")
    if args.dataset:
        fidelity.check_seeds_unused(
            [s for sub in args.subtasks or SUBTASKS for s in fidelity.fidelity_seeds(sub, args.skip_demos + args.demos)],
            dataset_seeds(args.dataset),
        )
    start = time.perf_counter()
    new, new_floor = (
        evaluate_fidelity(
            skills,
            args.demos,
            args.episodes,
            args.workers,
            args.action_noise,
            args.skip_demos,
            args.episode_seed,
            args.refine_steps,
            args.pace,
            args.subtasks,
        )
        if skills
        else ({}, None)
    )
    results, floor = {**earlier, **new}, new_floor or floor
    print(
        f"{args.demos} fresh {args.pace} demonstrations per subtask (action noise {args.action_noise}"
        + (f"; the first {args.skip_demos} left out" if args.skip_demos else "")
        + f"), {args.episodes} prior episodes per task"
        + (f" (seeds from {args.episode_seed})" if args.episodes else "")
        + ", "
        f"{time.perf_counter() - start:.0f} s\n"
    )
    print_fidelity(results, floor)
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"args": vars(args), "results": results, "noise_floor": floor}, f, indent=1)


if __name__ == "__main__":
    main()
