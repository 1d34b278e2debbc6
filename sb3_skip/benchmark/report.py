"""From finished runs to the results table, the learning-curve figure and ``docs/results.md``.

Final numbers are the mean of a run's last three evaluations (deterministic policy, true task
reward) and then mean +- standard error over seeds. The paper's claims are checked with fixed
rules, written next to each verdict: "solved" = final task success >= 80% (the issues' target);
"at the oracle's level" = final subtasks above 0 and >= 90% of the oracle's.
"""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_skip.benchmark.grid import METHODS, Profile, RunSpec
from sb3_skip.common.atomic import atomic_write, atomic_write_bytes
from sb3_skip.envs.kitchen import TASKS

SOLVED = 0.8
AT_LEVEL = 0.9


def _mean_se(values: Sequence[float]) -> tuple[float, float]:
    values = [v for v in values if v is not None]
    if not values:
        return math.nan, math.nan
    se = float(np.std(values, ddof=1) / np.sqrt(len(values))) if len(values) > 1 else 0.0
    return float(np.mean(values)), se


def run_rows(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per finished run."""
    rows = []
    for r in results:
        spec = r["spec"]
        rows.append(
            {
                "method": spec["method"],
                "task": spec["task"],
                "seed": spec["seed"],
                "env_steps": spec["env_steps"],
                "final_subtasks": r.get("final_subtasks"),
                "final_success": r.get("final_success"),
                "best_success": r.get("best_success"),
                "labels_used": r.get("labels_used"),
                **_final_model_columns(r.get("final_model")),
                "train_episodes": len(r["train"]["env_steps"]),
                "wall_min": None if r.get("wall_s") is None else round(r["wall_s"] / 60, 1),
                "cpu_min": None if r.get("cpu_s") is None else round(r["cpu_s"] / 60, 1),
            }
        )
    return sorted(rows, key=lambda row: (list(TASKS).index(row["task"]), _method_order(row["method"]), row["seed"]))


#: The final-model evaluation's modes and their column prefixes.
FINAL_MODES = {"deterministic": "det", "stochastic": "stoch"}


def _final_model_columns(final: dict[str, Any] | None) -> dict[str, float | None]:
    """``det_subtasks``, ``det_success``, ``stoch_subtasks``, ``stoch_success`` of a run's final model (None if not evaluated)."""
    columns: dict[str, float | None] = {}
    for mode, prefix in FINAL_MODES.items():
        measured = (final or {}).get(mode) or {}
        columns[f"{prefix}_subtasks"] = measured.get("mean_subtasks")
        columns[f"{prefix}_success"] = measured.get("success_rate")
    return columns


def _method_order(name: str) -> int:
    return list(METHODS).index(name) if name in METHODS else len(METHODS)


def aggregate(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean +- standard error over seeds, per method and task."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for row in run_rows(results):
        groups[(row["task"], row["method"])].append(row)
    table = []
    for (task, method), rows in groups.items():
        subtasks, subtasks_se = _mean_se([r["final_subtasks"] for r in rows])
        success, success_se = _mean_se([r["final_success"] for r in rows])
        labels = [r["labels_used"] for r in rows if r["labels_used"] is not None]
        final: dict[str, Any] = {}
        for prefix in FINAL_MODES.values():
            for kind in ("subtasks", "success"):
                column = f"{prefix}_{kind}"
                final[column], final[f"{column}_se"] = _mean_se([r[column] for r in rows])
            final[f"{prefix}_per_seed"] = {
                r["seed"]: r[f"{prefix}_subtasks"] for r in rows if r[f"{prefix}_subtasks"] is not None
            }
        table.append(
            {
                **final,
                "task": task,
                "method": method,
                "seeds": len(rows),
                "env_steps": " / ".join(f"{steps:,}" for steps in sorted({r["env_steps"] for r in rows})),
                "subtasks": subtasks,
                "subtasks_se": subtasks_se,
                "success": success,
                "success_se": success_se,
                "labels_used": float(np.mean(labels)) if labels else None,
            }
        )
    return sorted(table, key=lambda row: (list(TASKS).index(row["task"]), _method_order(row["method"])))


def write_csv(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """Rows as CSV (atomically)."""
    buffer = io.StringIO()
    if rows:
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return atomic_write_bytes(buffer.getvalue().encode(), path)


def curve_rows(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every evaluation of every run, long format (the raw data of the figure)."""
    rows = []
    for r in results:
        spec = r["spec"]
        for steps, subtasks, success in zip(r["eval"]["env_steps"], r["eval"]["subtasks"], r["eval"]["success"]):
            rows.append(
                {
                    "method": spec["method"],
                    "task": spec["task"],
                    "seed": spec["seed"],
                    "env_steps": steps,
                    "subtasks": subtasks,
                    "success": success,
                }
            )
    return rows


def _mean_curve(runs: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and standard error over seeds at the evaluation points every seed has."""
    common = sorted(set.intersection(*(set(r["eval"]["env_steps"]) for r in runs)))
    values = np.array([[dict(zip(r["eval"]["env_steps"], r["eval"]["subtasks"]))[s] for s in common] for r in runs])
    se = values.std(axis=0, ddof=1) / np.sqrt(len(runs)) if len(runs) > 1 else np.zeros(len(common))
    return np.array(common), values.mean(axis=0), se


def plot_curves(results: list[dict[str, Any]], path: str | Path, title: str = "") -> Path:
    """Learning curves as PNG: one panel per task, methods as lines (mean +- s.e. over seeds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_task: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for r in results:
        if r["eval"]["env_steps"]:
            by_task[r["spec"]["task"]][r["spec"]["method"]].append(r)
    tasks = [t for t in TASKS if t in by_task]
    if not tasks:
        raise ValueError("No finished run with evaluations to plot.")
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.4), squeeze=False)
    # One colour per method in every panel, so a line means the same method across tasks.
    methods = sorted({m for task in tasks for m in by_task[task]}, key=_method_order)
    colours = {m: f"C{i % 10}" for i, m in enumerate(methods)}
    for ax, task in zip(axes[0], tasks):
        for method in sorted(by_task[task], key=_method_order):
            steps, mean, se = _mean_curve(by_task[task][method])
            label = METHODS[method].label if method in METHODS else method
            ax.plot(steps, mean, color=colours[method], label=f"{label} (n={len(by_task[task][method])})")
            ax.fill_between(steps, mean - se, mean + se, color=colours[method], alpha=0.2)
        n = len(TASKS[task].subtasks)
        ax.set(
            title=f"{task}: {', '.join(TASKS[task].subtasks)}",
            xlabel="env steps",
            ylabel="subtasks completed (eval)",
            ylim=(-0.05, n + 0.05),
        )
        ax.grid(alpha=0.3)
    for ax in axes[0]:  # each panel lists its own methods (a task may have fewer runs)
        ax.legend(fontsize=7, loc="upper left")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110))
    plt.close(fig)
    return Path(path)


def _final(table: list[dict[str, Any]], task: str, method: str) -> dict[str, Any] | None:
    return next((row for row in table if row["task"] == task and row["method"] == method), None)


def check_claims(table: list[dict[str, Any]]) -> list[tuple[str, str]]:
    """The paper's claims and what the measured table says about each (claim, verdict)."""
    claims = []
    pairs = [(t, _final(table, t, "skip"), _final(table, t, "oracle")) for t in TASKS]
    pairs = [(t, s, o) for t, s, o in pairs if s and o]
    if pairs:
        level = [t for t, s, o in pairs if s["subtasks"] > 0 and s["subtasks"] >= AT_LEVEL * o["subtasks"]]
        neither = [t for t, s, o in pairs if s["subtasks"] == 0 and o["subtasks"] == 0]
        verdict = (
            f"at the oracle's level on {len(level)} of {len(pairs)} measured tasks ({', '.join(level) or 'none'}; "
            f"rule: final subtasks above 0 and >= {AT_LEVEL:.0%} of the oracle's)"
        )
        if neither:
            verdict += f"; neither completed a subtask on {', '.join(neither)}"
        if len(pairs) == len(TASKS):
            verdict += "; holds" if len(level) >= 5 else "; does not hold"
        claims.append(("SkiP matches the SPiRL oracle on 5 of 6 tasks", verdict))
    rows = [(t, _final(table, t, "skip-no-feedback")) for t in TASKS]
    rows = [(t, r) for t, r in rows if r]
    if rows:
        solved = [t for t, r in rows if r["success"] >= SOLVED]
        verdict = (
            f"solved {len(solved)} of {len(rows)} measured tasks ({', '.join(solved) or 'none'}; "
            f"solved = final success >= {SOLVED:.0%}); " + ("holds" if not solved else "does not hold")
        )
        claims.append(("Without feedback in extraction no task is solved", verdict))
    pairs = [(t, _final(table, t, "skip"), _final(table, t, "skip-sparse")) for t in TASKS]
    pairs = [(t, s, c) for t, s, c in pairs if s and c]
    if pairs:
        better = [t for t, s, c in pairs if s["subtasks"] > c["subtasks"]]
        verdict = f"preferences ahead on {len(better)} of {len(pairs)} measured tasks ({', '.join(better) or 'none'})"
        if len(pairs) == len(TASKS):
            verdict += "; holds" if len(better) >= 5 else "; does not hold"
        claims.append(("Preferences beat the learned sparse reward on 5 of 6 tasks", verdict))
    return claims


def _fmt(mean: float, se: float, percent: bool = False) -> str:
    if math.isnan(mean):
        return "n/a"
    if percent:
        return f"{mean:.0%} +- {se:.0%}"
    return f"{mean:.2f} +- {se:.2f}"


def _other_settings_note(other: list[tuple[RunSpec, dict[str, Any]]]) -> str:
    """Which runs of the store were measured with other settings than the grid's: ``(stored spec, grid's spec)``."""
    parts = []
    for spec, grid in other:
        stored = spec.to_dict()
        changed = ", ".join(f"{k} {stored[k]}" for k in stored if stored[k] != grid[k])
        parts.append(f"{spec.run_id} ({changed})")
    return (
        f"Measured with other settings than this grid's ({len(other)} runs, each counted with its own): "
        + "; ".join(parts)
        + ". The grid's own run of each replaces it once run into a fresh store."
    )


def _per_seed(values: dict[int, float]) -> str:
    return ", ".join(f"{values[seed]:.2f}" for seed in sorted(values))


def _final_models_markdown(table: list[dict[str, Any]], specs: list[RunSpec]) -> list[str]:
    """The final models' table (``sb3-skip evaluate`` after training), when the grid evaluates them."""
    episodes = max((s.final_episodes for s in specs), default=0)
    rows = [row for row in table if row["det_per_seed"] or row["stoch_per_seed"]]
    if not episodes or not rows:
        return []
    lines = [
        "",
        f"Final models ({episodes} episodes each, deterministic and stochastic policy; true task reward; mean +- s.e.",
        "over seeds, then each seed's mean in seed order):",
        "",
        "| task | method | seeds | env steps | deterministic: subtasks | per seed | task success | stochastic: subtasks | per seed | task success |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        label = METHODS[row["method"]].label if row["method"] in METHODS else row["method"]
        cells = [row["task"], label, str(row["seeds"]), row["env_steps"]]
        for prefix in FINAL_MODES.values():
            cells += [
                _fmt(row[f"{prefix}_subtasks"], row[f"{prefix}_subtasks_se"]),
                _per_seed(row[f"{prefix}_per_seed"]),
                _fmt(row[f"{prefix}_success"], row[f"{prefix}_success_se"], True),
            ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _label_budgets(specs: Sequence[RunSpec], profile: Profile) -> str:
    """The grid's execution-label budgets in words: one for all, each task's, or each method's own (the label curve)."""
    if any(METHODS[s.method].labels for s in specs):
        budgets = sorted({s.label_budget for s in specs})
        return f"execution labels per run: {', '.join(f'{b:,}' for b in budgets)} (each method's own)"
    tasks_of: dict[int, list[str]] = {}
    for spec in specs:
        if METHODS[spec.method].reward != "true":
            tasks = tasks_of.setdefault(spec.label_budget // METHODS[spec.method].label_factor, [])
            tasks += [spec.task] if spec.task not in tasks else []
    if len(tasks_of) > 1:
        each = "; ".join(f"{budget:,} on {', '.join(tasks)}" for budget, tasks in sorted(tasks_of.items(), reverse=True))
        return f"execution labels per preference run as shipped (preferences.yml): {each}"
    budget = next(iter(tasks_of), profile.label_budget or 1000)
    return f"{budget:,} execution labels per preference run (x3 for SkiP 3x)"


def results_markdown(
    results: list[dict[str, Any]], profile: Profile, specs: list[RunSpec], commands: list[str], figure: str
) -> str:
    """The text of ``docs/results.md`` for the finished ``results`` of the grid ``specs``."""
    table = aggregate(results)
    wanted = {s.run_id: s.to_dict() for s in specs}
    stored = [RunSpec.from_dict(r["spec"]) for r in results]
    other = [(spec, wanted[spec.run_id]) for spec in stored if spec.to_dict() != wanted.get(spec.run_id)]
    done = {spec.run_id for spec in stored}
    missing = [s.run_id for s in specs if s.run_id not in done]
    grid = {
        "methods": list(dict.fromkeys(s.method for s in specs)),
        "tasks": list(dict.fromkeys(s.task for s in specs)),
        "seeds": sorted({s.seed for s in specs}),
        "env_steps": specs[0].env_steps,
        "runs": len(specs),
    }
    lines = [
        "# Results: SkiP and its baselines on the kitchen tasks",
        "",
        "Generated by `sb3-skip benchmark` from the runs in this folder's results store; rerun the commands",
        "below to reproduce (finished runs are kept, missing ones are run).",
        "",
        f"Grid: profile **{profile.name}**, methods {', '.join(grid['methods'])}; tasks {', '.join(grid['tasks'])}; "
        f"seeds {', '.join(map(str, grid['seeds']))}; **{grid['env_steps']:,} env steps per run**; "
        f"{_label_budgets(specs, profile)}. "
        f"{len(results)} of {grid['runs']} runs finished.",
        "",
        f"The profile: {profile.note}"
        + (
            ""
            if grid["env_steps"] == profile.env_steps
            else f" (This grid's budget was set with --env-steps {grid['env_steps']}.)"
        ),
        "",
        "Final = mean of a run's last three evaluations (10 deterministic episodes each, true task reward),",
        "then mean +- standard error over seeds. Labels used = teacher answers during execution (skill",
        "extraction used 120 trajectory labels in addition).",
        "",
        "| task | method | seeds | env steps | subtasks completed | task success | labels used |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in table:
        label = METHODS[row["method"]].label if row["method"] in METHODS else row["method"]
        labels = "-" if row["labels_used"] is None else f"{row['labels_used']:.0f}"
        lines.append(
            f"| {row['task']} | {label} | {row['seeds']} | {row['env_steps']} | "
            f"{_fmt(row['subtasks'], row['subtasks_se'])} | {_fmt(row['success'], row['success_se'], True)} | {labels} |"
        )
    if other:
        lines += ["", _other_settings_note(other)]
    lines += _final_models_markdown(table, specs)
    lines += ["", f"![learning curves]({figure})", "", "## The paper's claims, here", ""]
    claims = check_claims(table)
    lines += [f"- **{claim}**: {verdict}." for claim, verdict in claims] or ["- No claim can be checked yet."]
    if missing:
        shown = (
            ", ".join(missing)
            if len(missing) <= 12
            else ", ".join(f"{name} {sum(1 for m in missing if m.startswith(name + '__'))}" for name in grid["methods"])
        )
        lines += ["", f"Runs of the grid not finished yet ({len(missing)}): {shown}."]
    lines += [
        "",
        "## Commands",
        "",
        "```bash",
        *commands,
        "```",
        "",
        "Per run (`runs/<method>__<task>__seed<S>/`): `spec.json`, `train.log` (the `sb3-skip train` command",
        "and its output), the zoo's folder (`evaluations.npz`, monitor CSV, config), `result.json`; kept beside it",
        "when the zoo folder stays out of git: `0.monitor.csv`, `evaluations.npz`, `sessions.txt`, `train_scalars.csv`.",
        "`results.csv` (one row per run), `summary.csv` (per method and task) and `curves.csv` (every",
        "evaluation) hold the numbers above.",
        "",
    ]
    return "\n".join(lines)
