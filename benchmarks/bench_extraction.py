"""Compare extracted skills: SkiP weighting vs no feedback, with the expert-only oracle as reference.

Usage:
  python benchmarks/bench_extraction.py --skills skip=skills.pt none=skills_none.pt oracle=skills_oracle.pt \
      [--episodes 50] [--heldout 30] [--workers 2] [--merge EARLIER.json ...] [--compare skip,none ...] \
      [--fidelity-demos 20] [--action-noise 0.05] [--out benchmarks/results/extraction.json]

Names of the form GROUP:RUN (e.g. ``skip:s1 skip:s2``, extractions with other seeds) are also
summarised per group: the mean over its runs and the standard error across runs. ``--merge
FILE.json ...`` reports earlier ``--out`` files together with new runs (or alone; ``FILE@OLD=NEW``
renames a group of that file): episode seeds and held-out demonstrations are fixed, so a model's
numbers do not depend on the invocation. ``--compare A,B`` tests two groups across their runs
(seeds): the share of run pairs in which A beats B and a permutation p-value.

(a) Held-out reconstruction: fresh scripted demonstrations (seeds the dataset never used) are cut
    into H-step windows; each window is encoded (posterior mean) and decoded with the true states;
    the table gives the mean squared error of the executed actions tanh(decoder) against the demo's.
(c) With ``--fidelity-demos N``: skill fidelity (``benchmarks/bench_fidelity.py``) on N fresh
    demonstrations of each subtask: posterior replay from the start state and one-skill
    end-effector / gripper errors, the checkpoints side by side.
(b) Behaviour: episodes from the kitchen's start state in which skills sampled from the learned
    prior are executed by the decoder for 280 env steps (28 skills, no RL); the table gives the mean
    number of subtasks completed per episode (any order), the share of episodes completing at least
    one, and the summed displacement of the subtask joints (how far objects were moved).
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

from sb3_skip.benchmark.stats import compare_runs  # noqa: E402
from sb3_skip.common.arguments import add_action_noise_argument  # noqa: E402
from sb3_skip.data import collect  # noqa: E402
from sb3_skip.envs import SUBTASKS, KitchenTaskEnv  # noqa: E402
from sb3_skip.skills import SkillCheckpoint, WindowSampler  # noqa: E402
from sb3_skip.skills.execution import SkillDecoder, rollout_prior_skills  # noqa: E402

#: Held-out demonstrations use this collection seed (the default dataset uses 0).
HELDOUT_SEED = 12_345
_CACHE: dict = {}


def _heldout_job(job: tuple[int, float]):
    index, action_noise = job
    th.set_num_threads(1)
    return collect.expert_episode(HELDOUT_SEED, index, action_noise=action_noise)


def _behaviour_job(args: tuple[str, str, int]) -> dict:
    name, path, seed = args
    th.set_num_threads(1)
    if path not in _CACHE:
        _CACHE[path] = SkillDecoder(SkillCheckpoint.load(path))
    if "env" not in _CACHE:
        _CACHE["env"] = KitchenTaskEnv(SUBTASKS)
    result = rollout_prior_skills(_CACHE["env"], _CACHE[path], seed=seed)
    return {"name": name, "seed": seed, "completed": result.subtasks_completed, "displacement": result.object_displacement}


@th.no_grad()
def reconstruction_error(checkpoint: SkillCheckpoint, sampler: WindowSampler) -> float:
    """Mean squared error of executed actions over every other window of the held-out demos."""
    model, errors = checkpoint.model.eval(), []
    horizon = checkpoint.config.horizon
    for episode in range(len(sampler)):
        states, actions = sampler.episode_windows(episode, stride=2)
        norm = checkpoint.normalizer(states)
        z = model.encode_mean(norm, actions)
        if checkpoint.config.decoder == "open_loop":
            predicted = model.decoder.rollout(z, horizon)
        else:
            predicted = model.decoder(norm[:, :horizon], z)
        errors.append(((th.tanh(predicted) - actions) ** 2).mean(dim=(1, 2)))
    return float(th.cat(errors).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--skills", nargs="+", default=[], help="NAME=CHECKPOINT pairs")
    parser.add_argument(
        "--merge",
        nargs="+",
        default=[],
        metavar="JSON[@OLD=NEW,...]",
        help="earlier --out files to report together with (or, without --skills, instead of) new runs, "
        "with the same --episodes and --heldout; @OLD=NEW renames group OLD of that file",
    )
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--heldout", type=int, default=30, help="fresh expert demonstrations for (a)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--compare",
        nargs="+",
        default=[],
        metavar="A,B",
        help="group pairs to test across runs: does A complete more subtasks (and reconstruct better) than B?",
    )
    parser.add_argument(
        "--fidelity-demos",
        type=int,
        default=0,
        help="also measure skill fidelity of the new --skills on this many fresh demonstrations per subtask",
    )
    add_action_noise_argument(parser, collect.DEMO_ACTION_NOISE)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    if not args.skills and not args.merge:
        parser.error("give --skills NAME=CHECKPOINT ... and/or --merge FILE.json ...")
    summary, rollouts = merged_results(args.merge, args.episodes, args.heldout, args.action_noise)
    skills = dict(pair.split("=", 1) for pair in args.skills)
    if set(skills) & set(summary):
        parser.error(f"{', '.join(sorted(set(skills) & set(summary)))} is already in a --merge file: choose another name.")
    pairs = [pair.split(",") for pair in args.compare]
    problem = compare_problem(pairs, list(summary) + list(skills))
    if problem:  # before any evaluation, which can take long
        parser.error(problem)
    if skills:
        new_summary, new_rollouts = evaluate(skills, args)
        summary.update(new_summary)
        rollouts += new_rollouts
    groups, comparisons = summarise_groups(summary), compare_groups(summary, pairs)
    print_report(summary, groups, comparisons)
    fidelity = None
    if args.fidelity_demos and skills:
        from bench_fidelity import evaluate_fidelity, print_fidelity

        fidelity, floor = evaluate_fidelity(skills, args.fidelity_demos, 0, args.workers, args.action_noise)
        print()
        print_fidelity(fidelity, floor)
        fidelity = {"results": fidelity, "noise_floor": floor}
    if args.out:
        with open(args.out, "w") as f:
            json.dump(
                {
                    "args": vars(args),
                    "summary": summary,
                    "groups": groups,
                    "comparisons": comparisons,
                    "rollouts": rollouts,
                    "fidelity": fidelity,
                },
                f,
                indent=1,
            )


def merged_results(paths: list[str], episodes: int, heldout: int, action_noise: float) -> tuple[dict, list]:
    """The summaries and rollouts of earlier runs of this script (same episodes and held-out demos)."""
    summary, rollouts = {}, []
    for spec in paths:
        path, _, renames = spec.partition("@")
        rename = dict(pair.split("=", 1) for pair in renames.split(",") if pair)
        with open(path) as f:
            earlier = _renamed(json.load(f), rename)
        # Files written before --action-noise existed all used DEMO_ACTION_NOISE's 0.05.
        used = (earlier["args"]["episodes"], earlier["args"]["heldout"], earlier["args"].get("action_noise", 0.05))
        if used != (episodes, heldout, action_noise):
            raise SystemExit(
                f"{path} used --episodes {used[0]} --heldout {used[1]} --action-noise {used[2]}; "
                f"merge only results of --episodes {episodes} --heldout {heldout} --action-noise {action_noise}."
            )
        twice = sorted(set(summary) & set(earlier["summary"]))
        if twice:
            raise SystemExit(f"{path} repeats {', '.join(twice)}: rename its groups with {path}@OLD=NEW.")
        summary.update(earlier["summary"])
        rollouts += earlier["rollouts"]
    return summary, rollouts


def _renamed(results: dict, rename: dict[str, str]) -> dict:
    """``results`` with every ``GROUP:RUN`` (or bare) name whose group is in ``rename`` renamed."""

    def name(old: str) -> str:
        group, sep, run = old.partition(":")
        return rename.get(group, group) + sep + run

    results["summary"] = {name(k): v for k, v in results["summary"].items()}
    results["rollouts"] = [{**r, "name": name(r["name"])} for r in results["rollouts"]]
    return results


def evaluate(skills: dict[str, str], args: argparse.Namespace) -> tuple[dict, list]:
    """(a) and (b) for each named checkpoint."""
    start = time.perf_counter()
    with mp.get_context("fork").Pool(args.workers) as pool:
        heldout = [r for r in pool.map(_heldout_job, [(i, args.action_noise) for i in range(args.heldout)]) if r is not None]
        sampler = WindowSampler(heldout, horizon=10)
        jobs = [(name, path, 1_000 + seed) for name, path in skills.items() for seed in range(args.episodes)]
        rollouts = pool.map(_behaviour_job, jobs, chunksize=1)
    summary = {}
    for name, path in skills.items():
        checkpoint = SkillCheckpoint.load(path)
        rows = [r for r in rollouts if r["name"] == name]
        counts = np.array([len(r["completed"]) for r in rows])
        per_subtask = {s: sum(s in r["completed"] for r in rows) for s in SUBTASKS}
        summary[name] = {
            "checkpoint": path,
            "weighting": checkpoint.info.get("extraction", {}).get("weighting"),
            "expert_only": checkpoint.info.get("extraction", {}).get("expert_only"),
            "heldout_reconstruction_mse": reconstruction_error(checkpoint, sampler),
            "subtasks_per_episode": float(counts.mean()),
            "subtasks_per_episode_se": float(counts.std(ddof=1) / np.sqrt(len(counts))) if len(counts) > 1 else float("nan"),
            "episodes_with_a_subtask": float((counts > 0).mean()),
            "object_displacement": float(np.mean([r["displacement"] for r in rows])),
            "episodes_completing_each_subtask": per_subtask,
        }
    print(
        f"{len(heldout)} held-out demonstrations ({sampler.num_windows.sum()} windows), "
        f"{args.episodes} prior-skill episodes per model, {time.perf_counter() - start:.0f} s"
    )
    return summary, rollouts


def print_report(summary: dict, groups: dict, comparisons: list[dict]) -> None:
    width = max([10] + [len(name) for name in summary])
    print(
        f"{'skills':<{width}} {'held-out recon MSE':>19} {'subtasks/episode (s.e.)':>24} {'episodes >=1':>13} {'object displacement':>20}"
    )
    for name, row in summary.items():
        per_episode = f"{row['subtasks_per_episode']:.2f} ({row['subtasks_per_episode_se']:.2f})"
        print(
            f"{name:<{width}} {row['heldout_reconstruction_mse']:>19.4f} {per_episode:>24} "
            f"{row['episodes_with_a_subtask']:>13.0%} {row['object_displacement']:>20.3f}"
        )
    for name, row in summary.items():
        print(f"{name}: episodes completing each subtask: {row['episodes_completing_each_subtask']}")
    if groups:
        print("\nper group (mean over runs, standard error across runs in brackets)")
        print(f"{'group':<{width}} {'runs':>5} {'held-out recon MSE':>22} {'subtasks/episode':>18} {'episodes >=1':>18}")
        for group, row in groups.items():
            cells = [
                f"{row[k]:.{d}f} ({row[k + '_se']:.{d}f})"
                for k, d in (("heldout_reconstruction_mse", 4), ("subtasks_per_episode", 2), ("episodes_with_a_subtask", 2))
            ]
            print(f"{group:<{width}} {row['runs']:>5} {cells[0]:>22} {cells[1]:>18} {cells[2]:>18}")
    if comparisons:
        print("\nacross runs: A beats B in what share of (run of A, run of B) pairs; one-sided permutation p-value")
    for c in comparisons:
        s, r = c["subtasks_per_episode"], c["reconstruction"]
        print(
            f"{c['a']} vs {c['b']} ({s['runs'][0]} vs {s['runs'][1]} runs): subtasks/episode {s['difference']:+.2f}, "
            f"A higher in {s['superiority']:.0%} of pairs, p = {s['p_value']:.4f}; held-out recon MSE "
            f"{-r['difference']:+.4f}, A lower in {r['superiority']:.0%} of pairs, p = {r['p_value']:.4f}"
        )


def group_members(summary: dict) -> dict[str, list[dict]]:
    """The rows of each ``GROUP:RUN`` name, by group."""
    members: dict[str, list[dict]] = {}
    for name, row in summary.items():
        if ":" in name:
            members.setdefault(name.split(":", 1)[0], []).append(row)
    return members


def compare_problem(pairs: list[list[str]], names: list[str]) -> str | None:
    """What is wrong with ``--compare`` pairs, given every ``GROUP:RUN`` name to be reported (None: nothing)."""
    runs = {group: len(rows) for group, rows in group_members(dict.fromkeys(names)).items()}
    for pair in pairs:
        if len(pair) != 2 or any(runs.get(g, 0) < 2 for g in pair):
            return (
                f"--compare takes A,B with two groups of >= 2 runs each; got {','.join(pair)!r} "
                f"(groups with >= 2 runs: {', '.join(g for g, n in runs.items() if n >= 2) or 'none'})."
            )
    return None


def compare_groups(summary: dict, pairs: list[list[str]]) -> list[dict]:
    """For each (A, B): across runs (seeds), does A complete more subtasks and reconstruct better than B?

    Each run is one number (its mean over episodes), since the extraction seed, not the episodes,
    is what varies most; see :func:`sb3_skip.benchmark.stats.compare_runs`.
    """
    members, comparisons = group_members(summary), []
    for pair in pairs:
        a, b = (members[g] for g in pair)
        behaviour = compare_runs([r["subtasks_per_episode"] for r in a], [r["subtasks_per_episode"] for r in b])
        # Lower reconstruction error is better: test -MSE.
        recon = compare_runs([-r["heldout_reconstruction_mse"] for r in a], [-r["heldout_reconstruction_mse"] for r in b])
        comparisons.append({"a": pair[0], "b": pair[1], "subtasks_per_episode": behaviour, "reconstruction": recon})
    return comparisons


def summarise_groups(summary: dict) -> dict:
    """Mean and standard error across the runs of each ``GROUP:RUN`` name (groups of >= 2 runs)."""
    groups = {}
    for group, rows in group_members(summary).items():
        if len(rows) < 2:
            continue
        out = {"runs": len(rows)}
        for key in ("heldout_reconstruction_mse", "subtasks_per_episode", "episodes_with_a_subtask", "object_displacement"):
            values = np.array([r[key] for r in rows])
            out[key], out[key + "_se"] = float(values.mean()), float(values.std(ddof=1) / np.sqrt(len(values)))
        groups[group] = out
    return groups


if __name__ == "__main__":
    main()
