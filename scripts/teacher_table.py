"""The teacher table: SkiP runs that differ only in their simulated teacher, side by side.

Usage:
  python scripts/teacher_table.py NAME=LOG_FOLDER [NAME=LOG_FOLDER ...] [--env KitchenMicrowave-v0] \
      [--episodes 20] [--seed 1000]

LOG_FOLDER is a run's zoo log folder (``-f`` of ``sb3-skip train`` or ``sb3-skip quickstart``). For each
run: the teacher and its noise settings (from the zoo's saved config), the labels it gave (answered
queries, of which "equal"; skipped queries), the evaluation curve of training (deterministic success
per evaluation, the paper's measure) and the **final** model's success over ``--episodes``
deterministic episodes with the true task reward (seeds ``--seed`` on, as the quickstart's report).
No model is chosen by the true reward.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch as th  # noqa: E402
import yaml  # noqa: E402

from sb3_skip.feedback import PreferenceStore  # noqa: E402
from sb3_skip.preferences.teachers import TEACHER_PRESETS  # noqa: E402
from sb3_skip.zoo.evaluation import evaluate, load_agent, make_eval_env  # noqa: E402

CALLBACK = "sb3_skip.preferences.callback.PreferenceCallback"


def _latest_run(folder: Path, env_id: str) -> Path:
    runs = sorted((folder / "sac").glob(f"{env_id}_*"), key=lambda p: int(p.name.rsplit("_", 1)[1]))
    if not runs:
        raise SystemExit(f"No zoo run of {env_id} under {folder}/sac: pass the folder given to -f.")
    return runs[-1]


def _teacher(run: Path, env_id: str) -> tuple[str, dict, str]:
    """Teacher name, noise settings (its preset's, with any --teacher-kwargs) and preference folder."""
    with open(run / env_id / "config.yml") as f:
        config = dict(yaml.load(f, Loader=yaml.UnsafeLoader))
    callbacks = config.get("callback") or []
    found = [c[CALLBACK] for c in callbacks if isinstance(c, dict) and CALLBACK in c]
    if not found:
        raise SystemExit(f"{run} is not a preference run (no {CALLBACK} in its config.yml).")
    options = found[0]
    teacher = options.get("teacher", "scripted")
    noise = {**TEACHER_PRESETS.get(teacher, {}), **(options.get("teacher_kwargs") or {})}
    return teacher, noise, options["state_dir"]


def summarise(name: str, folder: Path, env_id: str, episodes: int, seed: int) -> dict:
    run = _latest_run(folder, env_id)
    teacher, noise, state_dir = _teacher(run, env_id)
    counts = PreferenceStore(Path(state_dir) / "preferences.db").counts()
    labels = th.load(Path(state_dir) / "state.pt", weights_only=False)["labels"]["labels"]
    curve = np.load(run / "evaluations.npz")["successes"].mean(axis=1)
    env, _ = make_eval_env(env_id, True, None)
    final = evaluate(load_agent(run / f"{env_id}.zip"), env, episodes, seed=seed, deterministic=True)
    return {
        "name": name,
        "teacher": teacher + "".join(f", {k} {v:g}" for k, v in noise.items()),
        "answered": counts["answered"],
        "equal": int(np.sum(np.asarray(labels) == 0.5)),
        "skipped": counts["skipped"],
        "curve": curve,
        "final": float(np.mean(final.successes)),
        "episodes": episodes,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="NAME=LOG_FOLDER pairs")
    parser.add_argument("--env", default="KitchenMicrowave-v0")
    parser.add_argument("--episodes", type=int, default=20, help="final-model evaluation episodes")
    parser.add_argument("--seed", type=int, default=1000, help="first evaluation seed")
    args = parser.parse_args()
    pairs = [run.split("=", 1) for run in args.runs]
    if any(len(pair) != 2 for pair in pairs):
        parser.error("give runs as NAME=LOG_FOLDER")
    th.set_num_threads(1)
    rows = [summarise(name, Path(folder), args.env, args.episodes, args.seed) for name, folder in pairs]
    print("| run | teacher | labels (equal) | skipped | evaluations in training (success) | final model |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        curve = " ".join(f"{v:.0%}" for v in r["curve"])
        print(
            f"| {r['name']} | {r['teacher']} | {r['answered']} ({r['equal']}) | {r['skipped']} | {curve} | "
            f"{r['final']:.0%} of {r['episodes']} |"
        )


if __name__ == "__main__":
    main()
