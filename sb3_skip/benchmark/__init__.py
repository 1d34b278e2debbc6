"""``sb3-skip benchmark``: the paper's grid of methods x tasks x seeds, resumable, with plots and a table.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021, section 5. See :mod:`sb3_skip.benchmark.grid`
for the methods and profiles, :mod:`~sb3_skip.benchmark.store` for resuming,
:mod:`~sb3_skip.benchmark.runner` for the process pool / Ray, :mod:`~sb3_skip.benchmark.report`
for the figure, the tables and ``docs/results.md``. :mod:`~sb3_skip.benchmark.fidelity` is no part of
the grid: it measures a skill checkpoint's fidelity for the skill-fidelity benchmark.
"""

from __future__ import annotations

import os
import shlex
from collections.abc import Callable
from pathlib import Path

from sb3_skip.benchmark.grid import METHODS, PROFILES, Method, Profile, RunSpec, build_grid, train_command
from sb3_skip.benchmark.report import aggregate, check_claims, curve_rows, plot_curves, results_markdown, run_rows, write_csv
from sb3_skip.benchmark.runner import read_run, run_grid, run_one
from sb3_skip.benchmark.skills import prepare_skills
from sb3_skip.benchmark.store import ResultsStore
from sb3_skip.common.atomic import atomic_write_bytes

__all__ = [
    "METHODS",
    "PROFILES",
    "Method",
    "Profile",
    "ResultsStore",
    "RunSpec",
    "aggregate",
    "build_grid",
    "check_claims",
    "plot_curves",
    "read_run",
    "run_benchmark",
    "run_grid",
    "run_one",
    "train_command",
    "write_report",
]


def write_report(
    out: str | Path, profile: Profile, specs: list[RunSpec], commands: list[str], docs: str | Path | None = None
) -> Path:
    """Tables, figure and results markdown of whatever has finished in ``out``.

    :param out: the results store folder
    :param profile: the profile (for the budget description)
    :param specs: the grid (to list unfinished runs)
    :param commands: the commands that reproduce the results (into the markdown)
    :param docs: also write the markdown here (e.g. docs/results.md), with the figure path relative to it
    :return: the results markdown in ``out``
    """
    out = Path(out)
    store = ResultsStore(out)
    # Every run of the grid in the store, also one measured with other settings (the report says which).
    wanted = {s.run_id for s in specs}
    results = [r for r in store.results() if RunSpec.from_dict(r["spec"]).run_id in wanted]
    write_csv(run_rows(results), out / "results.csv")
    write_csv(aggregate(results), out / "summary.csv")
    write_csv(curve_rows(results), out / "curves.csv")
    figure = out / "curves.png"
    if any(r["eval"]["env_steps"] for r in results):
        plot_curves(results, figure, title=f"sb3-skip benchmark, profile {profile.name}")
    targets = [out / "results.md"] + ([Path(docs)] if docs else [])
    for target in targets:
        relative = Path(_relpath(figure, target.parent))
        text = results_markdown(results, profile, specs, commands, str(relative))
        atomic_write_bytes(text.encode(), target)
    return targets[0]


def _relpath(path: Path, start: Path) -> str:
    return os.path.relpath(path.resolve(), start.resolve())


def run_benchmark(
    profile: str,
    out: str | Path,
    workers: int = 1,
    ray_address: str | None = None,
    skills_dir: str | Path | None = None,
    dataset: str | None = None,
    methods: list[str] | None = None,
    tasks: list[str] | None = None,
    seeds: list[int] | None = None,
    env_steps: int | None = None,
    train_args: list[str] | None = None,
    label_budget: int | None = None,
    query_batch: int | None = None,
    docs: str | Path | None = None,
    report_only: bool = False,
    command: list[str] | None = None,
    report: Callable[[str], None] = print,
) -> Path:
    """Run (or resume) a profile's grid, then write the tables, the figure and the results markdown.

    :param profile: a name of :data:`PROFILES` (``quick``, ``suite``, ``paper``)
    :param out: results store folder
    :param workers: runs at once on this machine
    :param ray_address: run on a Ray cluster instead
    :param skills_dir: folder with ``skills-<key>.pt`` (missing ones are extracted there); default ``<out>/skills``
    :param dataset: offline dataset (for extraction and behaviour cloning); collected there if missing
    :param methods: narrow the grid to these methods
    :param tasks: narrow the grid to these task codes
    :param seeds: other seeds
    :param env_steps: another budget per run
    :param train_args: further ``sb3-skip train`` arguments of every run (a candidate default)
    :param label_budget: execution labels of every run without a budget of its own, instead of the profile's
    :param query_batch: queries per session of those runs, instead of the profile's
    :param docs: also write the markdown here
    :param report_only: only regenerate the report from finished runs
    :param command: executable prefix of ``sb3-skip`` (tests)
    :return: the results markdown
    """
    if profile not in PROFILES:
        raise ValueError(f"Unknown profile {profile!r}; valid: {sorted(PROFILES)}.")
    chosen = PROFILES[profile]
    specs = build_grid(chosen, methods, tasks, seeds, env_steps, train_args, label_budget, query_batch)
    skills_dir = Path(skills_dir) if skills_dir else Path(out) / "skills"
    invocation = [
        "sb3-skip",
        "benchmark",
        "--profile",
        profile,
        "--out",
        str(out),
        "--workers",
        str(workers),
        "--skills-dir",
        str(skills_dir),
    ]
    for flag, value in (
        ("--dataset", dataset),
        ("--env-steps", env_steps),
        ("--label-budget", label_budget),
        ("--query-batch", query_batch),
    ):
        if value is not None:
            invocation += [flag, str(value)]
    for flag, values in (("--methods", methods), ("--tasks", tasks), ("--seeds", seeds)):
        if values:
            invocation += [flag, *map(str, values)]
    if train_args:
        invocation += ["--train-args", shlex.join(train_args)]
    if not report_only:
        keys = [METHODS[s.method].skills for s in specs if METHODS[s.method].skills]
        skills = prepare_skills(keys, skills_dir, dataset, report, command)
        if any(METHODS[s.method].needs_dataset for s in specs) and dataset is None:
            raise ValueError("The grid has a method that pre-trains on the offline dataset: pass --dataset DIR.")
        results = run_grid(specs, out, skills, dataset, workers, ray_address, command, report)
        failed = [r for r in results if "error" in r]
        for r in failed:
            report(f"benchmark: {r['run_id']} failed: {r['error']}")
    return write_report(out, chosen, specs, [shlex.join(invocation)], docs)
