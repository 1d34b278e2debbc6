"""Running the grid: each run is one ``sb3-skip train`` process; a local process pool or Ray.

A run's outputs (the zoo's log folder, ``train.log``) stay in its folder of the results store; when
the process exits cleanly its evaluation curve, training-episode curve and labels used are read
back (:func:`read_run`) and written as the run's ``result.json``.

A finished run asked for again with more env steps (``--env-steps``) is continued, not rerun: its
final model goes on with ``sb3-skip train -i`` (which needs the replay buffer the first part saved:
``--train-args=--save-replay-buffer``) into a new zoo folder, a part; the run's curves join its parts
(``parts.json``). A killed continuation is retried from the same part, with the preference folder as
that part left it.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sb3_skip.benchmark.grid import METHODS, RunSpec, train_command
from sb3_skip.benchmark.store import RESULT_FILE, ResultsStore, write_json
from sb3_skip.benchmark.train_log import write_log_scalars

#: Folder of a run's zoo outputs (``-f``), inside the run folder.
ZOO_FOLDER = "zoo"
#: A continued run's parts, in its folder: each part's zoo run folder and the env step it started at.
PARTS_FILE = "parts.json"
#: The learned-reward state folders a run keeps under its zoo folder (``sb3-skip train``'s defaults).
PREFERENCE_FOLDERS = ("preferences", "sparse_reward")
#: Lines of ``train.log`` kept in ``train_log_tail.txt``.
LOG_TAIL_LINES = 80
#: A teacher callback's line for a query session or a resumed state (``PreferenceCallback: session 3 at ...``).
SESSION_LINE = re.compile(r"^\w+Callback: (session|resumed) ")


def _zoo_run_folder(run_dir: Path, spec: RunSpec) -> Path:
    from rl_zoo3.utils import get_latest_run_id

    algo_dir = run_dir / ZOO_FOLDER / METHODS[spec.method].algo
    run = get_latest_run_id(str(algo_dir), spec.env_id)
    if run == 0:
        raise FileNotFoundError(f"No zoo run folder under {algo_dir}; see {run_dir / 'train.log'}.")
    return algo_dir / f"{spec.env_id}_{run}"


def _zoo_run_number(folder: Path) -> int:
    return int(folder.name.rsplit("_", 1)[1])


def run_parts(run_dir: Path, spec: RunSpec) -> list[tuple[Path, int]]:
    """A finished run's zoo run folders in order, each with the env step its part started at.

    :return: one part starting at 0, or a continued run's parts (``parts.json``)
    """
    path = run_dir / PARTS_FILE
    if path.is_file():
        return [(run_dir / part["zoo_dir"], int(part["start"])) for part in json.loads(path.read_text())]
    result = run_dir / RESULT_FILE
    if result.is_file():  # its own folder, not a later one that a killed continuation left
        zoo_dir = json.loads(result.read_text()).get("zoo_dir")
        if zoo_dir:
            return [(run_dir / zoo_dir, 0)]
    return [(_zoo_run_folder(run_dir, spec), 0)]


def _training_curve(monitor_csv: Path, start: int = 0) -> dict[str, list[float]]:
    """Training episodes (stochastic policy, true task reward as the Monitor under the wrappers saw it).

    :param start: env steps before this Monitor's first episode (the earlier parts of a continued run)
    """
    steps, subtasks, success = [], [], []
    total = start
    with open(monitor_csv) as f:
        next(f)  # the Monitor's JSON header
        for row in csv.DictReader(f):
            total += int(float(row["l"]))
            steps.append(total)
            subtasks.append(float(row.get("subtasks_completed") or row["r"]))
            success.append(float(row.get("is_success", "False") == "True"))
    return {"env_steps": steps, "subtasks": subtasks, "success": success}


def _labels_used(run_dir: Path, spec: RunSpec) -> int | None:
    """Answered queries in the run's store(s) (preference pairs or, with ``--reward sparse``, states);
    None for a run without a teacher."""
    zoo = run_dir / ZOO_FOLDER
    stores = sorted(path for name in PREFERENCE_FOLDERS for path in (zoo / name).glob("*/preferences.db"))
    if not stores:
        return None
    if METHODS[spec.method].reward == "sparse":
        from sb3_skip.feedback.state_store import StateQueryStore as Store
    else:
        from sb3_skip.feedback.preference_store import PreferenceStore as Store
    return int(sum(Store(path).counts()["answered"] for path in stores))


def read_run(run_dir: Path, spec: RunSpec, parts: Sequence[tuple[Path, int]] | None = None) -> dict[str, Any]:
    """The curves and final numbers of a finished run, from the zoo's files.

    Evaluation: the zoo's ``evaluations.npz`` (deterministic policy; its returns are the true task
    reward, since the zoo reads the Monitor that sits under every wrapper, also in preference runs).

    :param parts: the run's zoo folders with the env step each started at (default :func:`run_parts`)
    """
    parts = list(parts) if parts is not None else run_parts(run_dir, spec)
    return {
        "zoo_dir": str(parts[-1][0].relative_to(run_dir)),
        **read_curves(parts, spec),
        "labels_used": _labels_used(run_dir, spec),
    }


def _evaluation_curve(zoo_dir: Path, scale: int) -> dict[str, list[float]]:
    path = zoo_dir / "evaluations.npz"
    if not path.is_file():
        return {"env_steps": [], "subtasks": [], "success": []}
    data = np.load(path)
    return {
        # A continued agent counts on from its saved step count, so these are the run's own env steps.
        "env_steps": [int(t) * scale for t in data["timesteps"]],
        "subtasks": [float(r) for r in data["results"].mean(axis=1)],
        "success": [float(s) for s in data["successes"].mean(axis=1)] if len(data["successes"]) else [],
    }


def read_curves(zoo_dir: Path | Sequence[tuple[Path, int]], spec: RunSpec) -> dict[str, Any]:
    """A run's evaluation and training curves and its final numbers (see :func:`read_run`).

    :param zoo_dir: a zoo run folder, or a continued run's parts in order (folder, env step it started at)
    """
    scale = METHODS[spec.method].steps_per_agent_step
    parts = [(Path(zoo_dir), 0)] if isinstance(zoo_dir, (str, Path)) else [(Path(f), int(s)) for f, s in zoo_dir]
    evaluation: dict[str, list[float]] = {"env_steps": [], "subtasks": [], "success": []}
    training: dict[str, list[float]] = {"env_steps": [], "subtasks": [], "success": []}
    for folder, start in parts:
        for key, values in _evaluation_curve(folder, scale).items():
            evaluation[key] += values
        monitors = sorted(folder.glob("*.monitor.csv"))
        if monitors:
            for key, values in _training_curve(monitors[0], start).items():
                training[key] += values
    last = evaluation["subtasks"][-3:]
    last_success = evaluation["success"][-3:]
    return {
        "eval": evaluation,
        "train": training,
        "final_subtasks": float(np.mean(last)) if last else None,
        "final_success": float(np.mean(last_success)) if last_success else None,
        "best_success": max(evaluation["success"]) if evaluation["success"] else None,
    }


def keep_small_files(run_dir: Path, parts: Sequence[tuple[Path, int]]) -> None:
    """Copy a finished run's small files out of its zoo folder, beside ``result.json``.

    The zoo folder (models, replay buffer: ~150 MB) stays out of version control (the store's
    ``.gitignore``); what analysis needs of it stays in: each part's monitor CSV and
    ``evaluations.npz`` (the first part's as ``0.monitor.csv``, ``evaluations.npz``; part k's prefixed
    ``partK-``), the teacher sessions of every part (``sessions.txt``), the scalars SB3 logged (alpha, the
    divergence, the losses: ``train_scalars.csv``) and the log's tail.
    """
    for number, (folder, _) in enumerate(parts, 1):
        prefix = "" if number == 1 else f"part{number}-"
        monitors = sorted(folder.glob("*.monitor.csv"))
        if monitors:
            shutil.copyfile(monitors[0], run_dir / f"{prefix}0.monitor.csv")
        if (folder / "evaluations.npz").is_file():
            shutil.copyfile(folder / "evaluations.npz", run_dir / f"{prefix}evaluations.npz")
    log = run_dir / "train.log"
    if not log.is_file():
        return
    lines = log.read_text(errors="replace").splitlines()
    sessions = [line for line in lines if SESSION_LINE.match(line)]
    if sessions:
        (run_dir / "sessions.txt").write_text("\n".join(sessions) + "\n")
    (run_dir / "train_log_tail.txt").write_text("\n".join(lines[-LOG_TAIL_LINES:]) + "\n")
    write_log_scalars(lines, run_dir / "train_scalars.csv")


def _wait(process: subprocess.Popen) -> tuple[int, float | None]:
    """Exit status and CPU seconds of a finished child (its own, even with other runs in parallel)."""
    if not hasattr(os, "wait4"):  # not on Windows
        return process.wait(), None
    _, status, usage = os.wait4(process.pid, 0)
    process.returncode = os.waitstatus_to_exitcode(status)
    return process.returncode, round(usage.ru_utime + usage.ru_stime, 1)


def _preferences_as_the_part_left_them(run_dir: Path, part: int) -> None:
    """Before continuing a run's ``part``: keep its preference folders, or restore them when kept already.

    A continuation killed midway has moved the labels, reward model and schedule past the model it
    continues; its retry starts from the folders as the part being continued left them.
    """
    zoo = run_dir / ZOO_FOLDER
    kept = zoo / f"preferences-before-part{part + 1}"
    if kept.is_dir():
        for name in PREFERENCE_FOLDERS:
            if (zoo / name).exists():
                shutil.rmtree(zoo / name)
            if (kept / name).is_dir():
                shutil.copytree(kept / name, zoo / name)
        return
    staging = kept.with_name(kept.name + ".partial")
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir()
    for name in PREFERENCE_FOLDERS:
        if (zoo / name).is_dir():
            shutil.copytree(zoo / name, staging / name)
    staging.rename(kept)  # complete or absent


def continuation_problem(run_dir: Path, spec: RunSpec, previous: RunSpec) -> str | None:
    """Why the finished run ``previous`` cannot be continued to ``spec``'s budget (None: it can)."""
    try:
        last = run_parts(run_dir, previous)[-1][0]
    except FileNotFoundError as error:
        return f"Run {spec.run_id} in {run_dir} cannot be continued: {error}"
    for path in (last / f"{spec.env_id}.zip", last / "replay_buffer.pkl"):
        if not path.is_file():
            return (
                f"Run {spec.run_id} in {run_dir} cannot go on from {previous.env_steps} to {spec.env_steps} env steps: "
                f"{path} is missing (a run is continued from its final model and replay buffer: make it with "
                "--train-args=--save-replay-buffer), or use another --out."
            )
    return None


def _continuation(run_dir: Path, spec: RunSpec, previous: RunSpec) -> tuple[list[tuple[Path, int]], Path]:
    """A finished run's parts and the model that a continuation to ``spec``'s budget starts from.

    Zoo folders after the last part (a killed continuation's) are removed.
    """
    parts = run_parts(run_dir, previous)
    last = parts[-1][0]
    model = last / f"{spec.env_id}.zip"
    problem = continuation_problem(run_dir, spec, previous)
    if problem is not None:
        raise FileNotFoundError(problem)
    for folder in last.parent.glob(f"{spec.env_id}_*"):
        if folder.is_dir() and folder.name.rsplit("_", 1)[1].isdigit() and _zoo_run_number(folder) > _zoo_run_number(last):
            shutil.rmtree(folder)
    _preferences_as_the_part_left_them(run_dir, len(parts))
    return parts, model


def run_one(
    spec_dict: dict[str, Any], root: str, skills: dict[str, str | None], dataset: str | None, command: list[str] | None = None
) -> dict[str, Any]:
    """Run one grid cell to the end and record its result (also what a Ray task calls).

    A finished run with fewer env steps than ``spec_dict`` asks for is continued from its final model
    (see the module docstring).

    :param spec_dict: :meth:`RunSpec.to_dict`
    :param root: the results store's folder (shared by every worker)
    :param skills: checkpoint path per skill key (None = embedded default)
    :param dataset: offline dataset for methods that need it
    :param command: the executable prefix (default: this Python's ``-m sb3_skip.cli.main``)
    :return: the run's result (also written to ``result.json``), or ``{"error": ...}`` when it failed
    """
    spec = RunSpec.from_dict(spec_dict)
    store = ResultsStore(root)
    method = METHODS[spec.method]
    skill_path = skills.get(method.skills) if method.skills else None
    previous = store.extends(spec)
    parts: list[tuple[Path, int]] = []
    if previous is None:
        run_dir = store.start(spec)
        args = train_command(spec, run_dir / ZOO_FOLDER, skill_path, dataset)
    else:
        run_dir = store.run_dir(spec.run_id)
        try:
            parts, model = _continuation(run_dir, spec, previous)
        except FileNotFoundError as error:
            return {"run_id": spec.run_id, "error": str(error)}
        more = replace(spec, env_steps=spec.env_steps - previous.env_steps)
        args = [*train_command(more, run_dir / ZOO_FOLDER, skill_path, dataset), "-i", str(model)]
    argv = [*(command or [sys.executable, "-m", "sb3_skip.cli.main"]), *args]
    # One torch thread per run (runs are the parallelism); unbuffered so train.log can be followed live.
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    start = time.time()
    with open(run_dir / "train.log", "a" if previous else "w") as log:
        log.write(" ".join(argv) + "\n")
        log.flush()
        process = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=run_dir)
        rc, cpu = _wait(process)
    wall = time.time() - start
    if rc != 0:
        return {"run_id": spec.run_id, "error": f"exit status {rc}; see {run_dir / 'train.log'}", "wall_s": wall}
    if previous is not None:
        new_part = _zoo_run_folder(run_dir, spec)
        if new_part == parts[-1][0]:
            return {"run_id": spec.run_id, "error": f"the continuation wrote no new zoo folder; see {run_dir / 'train.log'}"}
        parts.append((new_part, previous.env_steps))
    result = {
        "run_id": spec.run_id,
        "command": ["sb3-skip", *args],
        "wall_s": round(wall, 1),
        "cpu_s": cpu,
        **read_run(run_dir, spec, parts or None),
    }
    if spec.final_episodes:
        try:
            result["final_model"] = evaluate_final_model(run_dir, spec, command, env)
        except (subprocess.CalledProcessError, FileNotFoundError) as error:
            return {"run_id": spec.run_id, "error": f"final-model evaluation failed ({error}); see {run_dir / 'evaluate.log'}"}
    if previous is not None:
        earlier = json.loads((run_dir / RESULT_FILE).read_text())
        result["earlier_commands"] = [*earlier.get("earlier_commands", []), earlier.get("command")]
        for key in ("wall_s", "cpu_s"):  # the whole run's, over its parts
            if result[key] is not None and earlier.get(key) is not None:
                result[key] = round(result[key] + earlier[key], 1)
        write_json(run_dir / PARTS_FILE, [{"zoo_dir": str(f.relative_to(run_dir)), "start": s} for f, s in parts])
    keep_small_files(run_dir, parts or run_parts(run_dir, spec))
    store.finish(spec, result)
    return result


def evaluate_final_model(
    run_dir: Path, spec: RunSpec, command: list[str] | None = None, env: dict[str, str] | None = None
) -> dict[str, Any]:
    """``sb3-skip evaluate`` of a finished run's final model, deterministic and stochastic.

    The final model, not the best evaluation: a model chosen with the true reward is no result of
    learning from a learned one.

    :return: per mode (``deterministic``, ``stochastic``): episodes, mean subtasks, task success and the
        subtasks of every episode
    """
    zoo_dir = _zoo_run_folder(run_dir, spec)
    model = zoo_dir / f"{spec.env_id}.zip"
    if not model.is_file():
        raise FileNotFoundError(f"No final model at {model}")
    prefix = command or [sys.executable, "-m", "sb3_skip.cli.main"]
    final: dict[str, Any] = {}
    with open(run_dir / "evaluate.log", "w") as log:
        for mode in ("deterministic", "stochastic"):
            out = run_dir / f"final_{mode}.json"
            argv = [*prefix, "evaluate", "--model", str(model), "--env", spec.env_id, "--episodes", str(spec.final_episodes)]
            argv += ["--json", str(out), *(["--deterministic"] if mode == "deterministic" else [])]
            log.write(" ".join(argv) + "\n")
            log.flush()
            subprocess.run(argv, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=run_dir, check=True)
            with open(out) as f:
                data = json.load(f)
            final[mode] = {k: data[k] for k in ("episodes", "mean_subtasks", "success_rate", "subtasks")}
    return final


def run_grid(
    specs: Iterable[RunSpec],
    root: str | Path,
    skills: dict[str, str | None],
    dataset: str | None = None,
    workers: int = 1,
    ray_address: str | None = None,
    command: list[str] | None = None,
    report: Callable[[str], None] = print,
) -> list[dict[str, Any]]:
    """Run every unfinished run of ``specs``; finished ones are skipped.

    :param specs: the grid
    :param root: results store folder
    :param skills: checkpoint path per skill key
    :param dataset: offline dataset (for the methods that pre-train on it)
    :param workers: runs at once (local process pool; each run is its own process with one torch thread)
    :param ray_address: run on this Ray cluster instead (one run per Ray task, 1 CPU each); the
        results folder must be on storage every node sees
    :param command: executable prefix of ``sb3-skip`` (tests)
    :param report: where progress lines go
    :return: the results of the runs done now (errors included)
    """
    store = ResultsStore(root)
    specs = list(specs)
    todo = [s for s in specs if not store.is_finished(s)]
    for spec in todo:
        previous = store.extends(spec)
        problem = previous and continuation_problem(store.run_dir(spec.run_id), spec, previous)
        if problem:
            raise ValueError(problem)
    report(f"benchmark: {len(specs) - len(todo)} of {len(specs)} runs already finished, {len(todo)} to run")
    root = str(Path(root).resolve())
    if ray_address is not None:
        return _run_on_ray(todo, root, skills, dataset, ray_address, command, report)
    results = []
    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        futures = {pool.submit(run_one, s.to_dict(), root, skills, dataset, command): s for s in todo}
        for future in as_completed(futures):
            result = future.result()
            results.append(result)
            report(_progress_line(result, len(results), len(todo)))
    return results


def _progress_line(result: dict[str, Any], done: int, total: int) -> str:
    if "error" in result:
        return f"[{done}/{total}] {result['run_id']} FAILED: {result['error']}"
    success = result.get("final_success")
    shown = "n/a" if success is None else f"{success:.0%}"
    return (
        f"[{done}/{total}] {result['run_id']}: final success {shown}, "
        f"labels {result.get('labels_used')}, {result['wall_s'] / 60:.1f} min"
    )


def _run_on_ray(
    todo: list[RunSpec],
    root: str,
    skills: dict[str, str | None],
    dataset: str | None,
    address: str,
    command: list[str] | None,
    report: Callable[[str], None],
) -> list[dict[str, Any]]:
    try:
        import ray
    except ImportError as e:
        raise ValueError('--ray-address needs Ray: pip install "sb3-skip[ray]" (or pip install ray).') from e
    ray.init(address=address)
    remote = ray.remote(num_cpus=1)(run_one)
    pending = {remote.remote(s.to_dict(), root, skills, dataset, command): s for s in todo}
    results = []
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            pending.pop(ref)
            results.append(ray.get(ref))
            report(_progress_line(results[-1], len(results), len(todo)))
    return results
