"""Record a run made outside ``sb3-skip benchmark`` (a plain ``sb3-skip train``) in a results store.

The run's curves are read from its zoo folder (``evaluations.npz``, the monitor CSV) and copied with
its ``args.yml`` / ``config.yml`` into ``STORE/runs/<method>__<task>__seed<S>/``, beside a
``result.json`` as the benchmark writes it, so the store's report (``sb3-skip benchmark --report-only``)
counts it, with its own settings. The final model's evaluation comes from ``sb3-skip evaluate --json``
files, or, for a run whose model is gone, from the means it printed.

    python scripts/record_run.py --store benchmarks/results/suite --method skip --task kb --seed 0 \\
        --env-steps 300000 --run logs/sac/KitchenKettleBottomBurner-v0_1 \\
        --final-json final_deterministic.json final_stochastic.json --command "sb3-skip train ..."
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from sb3_skip.benchmark.grid import METHODS, RunSpec
from sb3_skip.benchmark.runner import read_curves
from sb3_skip.benchmark.store import SPEC_FILE, ResultsStore, write_json

#: The files of a zoo run that the store keeps (small; the model and the replay buffer stay out).
KEPT = ("evaluations.npz", "0.monitor.csv", "args.yml", "config.yml", "sessions.txt", "train_log_tail.txt")


def _mean_pair(text: str) -> tuple[float, float]:
    subtasks, success = (float(v) for v in text.split(","))
    return subtasks, success


def final_model(jsons: list[str] | None, means: list[str] | None, episodes: int) -> dict | None:
    """The ``final_model`` entry: from ``evaluate --json`` files (deterministic, stochastic) or printed means."""
    if jsons:
        out = {}
        for mode, path in zip(("deterministic", "stochastic"), jsons):
            data = json.loads(Path(path).read_text())
            out[mode] = {k: data[k] for k in ("episodes", "mean_subtasks", "success_rate", "subtasks")}
        return out
    if means:
        return {
            mode: {"episodes": episodes, "mean_subtasks": m[0], "success_rate": m[1], "subtasks": []}
            for mode, m in zip(("deterministic", "stochastic"), (None if t == "-" else _mean_pair(t) for t in means))
            if m is not None
        }
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", required=True, help="the results store (sb3-skip benchmark --out)")
    parser.add_argument("--method", required=True, choices=sorted(METHODS))
    parser.add_argument("--task", required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--env-steps", type=int, required=True, help="the run's budget in env steps")
    parser.add_argument("--label-budget", type=int, default=1000)
    parser.add_argument("--query-batch", type=int, default=128, help="queries per session (preference runs)")
    parser.add_argument("--run", required=True, help="the zoo run folder (evaluations.npz, 0.monitor.csv)")
    parser.add_argument("--labels", type=int, default=None, help="labels the run used (preference runs)")
    parser.add_argument("--final-json", nargs=2, default=None, metavar=("DET", "STOCH"), help="sb3-skip evaluate --json files")
    parser.add_argument(
        "--final",
        nargs=2,
        default=None,
        metavar=("DET", "STOCH"),
        help="printed means SUBTASKS,SUCCESS per mode ('-': not measured)",
    )
    parser.add_argument("--final-episodes", type=int, default=50)
    parser.add_argument("--command", default=None, help="the command that made the run")
    parser.add_argument("--source", default=None, help="where the run's full outputs are kept")
    parser.add_argument("--extra", default="", help="the run's extra sb3-skip train arguments (part of its spec)")
    args = parser.parse_args(argv)

    spec = RunSpec(
        args.method,
        args.task,
        args.seed,
        args.env_steps,
        label_budget=args.label_budget,
        query_batch=args.query_batch,
        extra=tuple(args.extra.split()),
        final_episodes=args.final_episodes if (args.final_json or args.final) else 0,
    )
    run = Path(args.run)
    if not (run / "evaluations.npz").is_file():
        parser.error(f"{run} has no evaluations.npz: pass the zoo run folder")
    store = ResultsStore(args.store)
    folder = store.run_dir(spec.run_id)
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    write_json(folder / SPEC_FILE, spec.to_dict())
    for name in KEPT:
        if (run / name).is_file():
            shutil.copy2(run / name, folder / name)
    result = {
        "run_id": spec.run_id,
        "command": args.command.split() if args.command else None,
        "recorded_from": args.source or str(run),
        "zoo_dir": ".",
        **read_curves(folder, spec),
        "labels_used": args.labels,
        "wall_s": None,  # not measured by the store (the run's own folder may say)
        "cpu_s": None,
    }
    final = final_model(args.final_json, args.final, args.final_episodes)
    if final is not None:
        result["final_model"] = final
    store.finish(spec, result)
    print(f"recorded {spec.run_id} in {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
