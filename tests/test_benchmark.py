"""The benchmark grid on a tiny grid: resume, aggregation, plot, report, and the commands it runs.

The runs use a stand-in for ``sb3-skip train`` that writes what RL Zoo writes (``evaluations.npz``,
a monitor CSV) with a known curve, so the tests take seconds; the command lines themselves are
checked against the real ``sb3-skip`` parser.
"""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sb3_skip.benchmark import METHODS, PROFILES, ResultsStore, build_grid, run_benchmark, train_command
from sb3_skip.benchmark.report import aggregate, check_claims, results_markdown
from sb3_skip.benchmark.skills import prepare_skills
from sb3_skip.benchmark.train_log import log_tables
from sb3_skip.cli.main import build_parser

ROOT = Path(__file__).resolve().parents[1]

FAKE_TRAIN = textwrap.dedent(
    """
    import argparse, json, os, sys
    from pathlib import Path
    import numpy as np

    calls = Path(os.environ["FAKE_CALLS"])
    with open(calls, "a") as f:
        f.write(" ".join(sys.argv[1:]) + "\\n")
    if sys.argv[1] == "evaluate":  # the final model's evaluation: deterministic 1 subtask, stochastic half
        p = argparse.ArgumentParser()
        p.add_argument("cmd"); p.add_argument("--model"); p.add_argument("--json"); p.add_argument("--episodes", type=int)
        p.add_argument("--deterministic", action="store_true")
        args, _ = p.parse_known_args()
        assert Path(args.model).is_file(), args.model
        subtasks = [1] * args.episodes if args.deterministic else [i % 2 for i in range(args.episodes)]
        result = {"episodes": args.episodes, "mean_subtasks": float(np.mean(subtasks)), "subtasks": subtasks,
                  "success_rate": float(np.mean(subtasks))}
        Path(args.json).write_text(json.dumps(result))
        sys.exit(0)
    p = argparse.ArgumentParser()
    p.add_argument("cmd"); p.add_argument("--algo"); p.add_argument("--env"); p.add_argument("-n", type=int)
    p.add_argument("-f"); p.add_argument("--seed", type=int); p.add_argument("--eval-freq", type=int)
    p.add_argument("-i", default="")
    args, _ = p.parse_known_args()
    if os.environ.get("FAKE_FAIL") and os.environ["FAKE_FAIL"] in " ".join(sys.argv):
        sys.exit(3)
    # A continued agent (-i) counts on from the step count its model holds, as sb3-skip train's does.
    start = int(Path(args.i).read_text().split(":")[1]) if args.i else 0
    algo_dir = Path(args.f) / args.algo
    number = 1 + max([int(d.name.rsplit("_", 1)[1]) for d in algo_dir.glob(f"{args.env}_*")] or [0])
    run = algo_dir / f"{args.env}_{number}"
    run.mkdir(parents=True)
    (run / f"{args.env}.zip").write_text(f"model:{start + args.n}")
    if "--save-replay-buffer" in sys.argv:
        (run / "replay_buffer.pkl").write_bytes(b"buffer")
    if "--reward preferences" in " ".join(sys.argv):  # the preference folder: one line per part trained
        prefs = Path(args.f) / "preferences" / f"{args.algo}_{args.env}_seed{args.seed}"
        prefs.mkdir(parents=True, exist_ok=True)
        with open(prefs / "parts.txt", "a") as f:
            f.write(f"{start}\\n")
        print(f"PreferenceCallback: session 1 at {start + args.n} steps")
    print("-" * 24 + "\\n| time/ | |\\n|    total_timesteps | %d |\\n| train/ | |\\n|    alpha | 0.5 |\\n" % (start + args.n) + "-" * 24)
    if os.environ.get("FAKE_FAIL_LATE") and os.environ["FAKE_FAIL_LATE"] in " ".join(sys.argv):
        sys.exit(4)  # killed after writing part of its outputs
    # A known curve: success rises with steps; the "skip" skills reach 1, the "none" skills stay at 0.
    level = 0.0 if "skills-none" in " ".join(sys.argv) else 1.0
    t = start + np.arange(1, args.n // args.eval_freq + 1) * args.eval_freq
    frac = np.minimum(1.0, t / t[-1])[:, None] * np.ones((1, 4))
    successes = (frac * level >= 0.5).astype(float)
    np.savez(run / "evaluations.npz", timesteps=t, results=successes.copy(), successes=successes, ep_lengths=np.ones_like(successes))
    with open(run / "0.monitor.csv", "w") as f:
        f.write('#{"t_start": 0, "env_id": "x"}\\nr,l,t,is_success,subtasks_completed\\n')
        for i in range(5):
            f.write(f"{level},100,{i},{bool(level)},{int(level)}\\n")
    """
)


@pytest.fixture()
def fake(tmp_path, monkeypatch):
    script = tmp_path / "fake_train.py"
    script.write_text(FAKE_TRAIN)
    calls = tmp_path / "calls.txt"
    calls.touch()
    monkeypatch.setenv("FAKE_CALLS", str(calls))
    skills_dir = tmp_path / "skills"
    skills_dir.mkdir()
    for key in ("skip", "none", "oracle"):
        (skills_dir / f"skills-{key}.pt").write_bytes(b"checkpoint")
    return {"command": [sys.executable, str(script)], "calls": calls, "skills_dir": skills_dir}


def _calls(fake) -> list[str]:
    return fake["calls"].read_text().splitlines()


def _run(tmp_path, fake, env_steps=20_000, **kwargs):
    return run_benchmark(
        "quick",
        tmp_path / "results",
        workers=2,
        skills_dir=fake["skills_dir"],
        env_steps=env_steps,
        command=fake["command"],
        report=lambda line: None,
        **kwargs,
    )


@pytest.mark.slow
def test_resume_skips_finished_runs_and_restarts_killed_ones(tmp_path, fake, monkeypatch):
    monkeypatch.setenv("FAKE_FAIL", "KitchenKettle-v0 --reward true")  # the k oracle run "dies"
    _run(tmp_path, fake)
    assert len(_calls(fake)) == 6
    store = ResultsStore(tmp_path / "results")
    assert len(store.results()) == 5
    killed = store.run_dir("oracle__k__seed0")
    assert killed.is_dir() and not (killed / "result.json").exists()
    (killed / "stale.txt").write_text("half-written leftovers")

    monkeypatch.delenv("FAKE_FAIL")
    _run(tmp_path, fake)
    calls = _calls(fake)
    assert len(calls) == 7, "only the unfinished run is run again"
    assert "KitchenKettle-v0" in calls[-1] and "skills-oracle" in calls[-1]
    assert not (killed / "stale.txt").exists(), "a killed run restarts in a clean folder"
    assert len(store.results()) == 6

    _run(tmp_path, fake)
    assert len(_calls(fake)) == 7, "a finished grid runs nothing"
    with pytest.raises(ValueError, match="made with other settings .*env_steps: 20000 there, 10000 now"):
        run_benchmark(
            "quick",
            tmp_path / "results",
            skills_dir=fake["skills_dir"],
            env_steps=10_000,
            command=fake["command"],
            report=lambda line: None,
        )
    # More env steps continue a finished run, which needs the replay buffer it did not save.
    with pytest.raises(ValueError, match="cannot go on from 20000 to 30000 env steps: .*replay_buffer.pkl is missing"):
        _run(tmp_path, fake, env_steps=30_000)
    assert len(_calls(fake)) == 7


@pytest.mark.slow
def test_more_env_steps_continue_a_finished_run_and_a_killed_continuation_retries_its_part(tmp_path, fake, monkeypatch):
    def run(env_steps):
        return run_benchmark(
            "quick",
            tmp_path / "results",
            skills_dir=fake["skills_dir"],
            methods=["skip"],
            tasks=["m"],
            env_steps=env_steps,
            train_args=["--save-replay-buffer"],
            command=fake["command"],
            report=lambda line: None,
        )

    run(20_000)
    store = ResultsStore(tmp_path / "results")
    folder = store.run_dir("skip__m__seed0")
    zoo = folder / "zoo"
    prefs = zoo / "preferences" / "sac_KitchenMicrowave-v0_seed0" / "parts.txt"
    monkeypatch.setenv("FAKE_FAIL_LATE", "KitchenMicrowave-v0")
    run(50_000)  # killed midway: still finished at 20k, its partial part and preference lines left behind
    assert json.loads((folder / "result.json").read_text())["spec"]["env_steps"] == 20_000
    assert (zoo / "sac" / "KitchenMicrowave-v0_2").is_dir() and prefs.read_text().split() == ["0", "2000"]
    monkeypatch.delenv("FAKE_FAIL_LATE")
    run(50_000)
    calls = [c for c in _calls(fake) if c.startswith("train")]
    first_part = str(zoo / "sac" / "KitchenMicrowave-v0_1" / "KitchenMicrowave-v0.zip")
    assert calls[-1].endswith(f"-i {first_part}") and " -n 3000 " in calls[-1], calls[-1]
    # The retry started from the preference folder as the first part left it, in a clean second part.
    assert prefs.read_text().split() == ["0", "2000"]
    assert not (zoo / "sac" / "KitchenMicrowave-v0_3").exists()
    result = json.loads((folder / "result.json").read_text())
    assert result["spec"]["env_steps"] == 50_000 and len(result["earlier_commands"]) == 1
    assert result["zoo_dir"] == "zoo/sac/KitchenMicrowave-v0_2"
    assert json.loads((folder / "parts.json").read_text()) == [
        {"zoo_dir": "zoo/sac/KitchenMicrowave-v0_1", "start": 0},
        {"zoo_dir": "zoo/sac/KitchenMicrowave-v0_2", "start": 20_000},
    ]
    # One curve over both parts: evaluations every 10k env steps to 50k, training episodes on from 20k.
    assert result["eval"]["env_steps"] == [10_000, 20_000, 30_000, 40_000, 50_000]
    assert result["train"]["env_steps"] == [100, 200, 300, 400, 500, 20_100, 20_200, 20_300, 20_400, 20_500]
    assert (zoo / "preferences-before-part2" / "preferences").is_dir()  # kept out of git with zoo/
    # What analysis needs of each part is kept beside result.json, outside the ignored zoo folder.
    assert (tmp_path / "results" / ".gitignore").read_text().splitlines()[-2:] == ["runs/*/zoo/", "runs/*/train.log"]
    for name in ("0.monitor.csv", "evaluations.npz", "part2-0.monitor.csv", "part2-evaluations.npz"):
        assert (folder / name).is_file(), name
    assert np.load(folder / "part2-evaluations.npz")["timesteps"].tolist() == [3000, 4000, 5000]
    assert (folder / "sessions.txt").read_text().splitlines() == [
        "PreferenceCallback: session 1 at 2000 steps",
        "PreferenceCallback: session 1 at 5000 steps",  # the killed attempt's, left in the log
        "PreferenceCallback: session 1 at 5000 steps",
    ]
    scalars = (folder / "train_scalars.csv").read_text().splitlines()
    assert scalars == ["time/total_timesteps,train/alpha", "2000.0,0.5", "5000.0,0.5", "5000.0,0.5"]


SB3_LOG = """
Eval num_timesteps=1000, episode_reward=0.00 +/- 0.00
------------------------------------
| preferences/          |          |
|    labels             | 128      |
| rollout/              |          |
|    subtasks_completed | 0.25     |
| time/                 |          |
|    total_timesteps    | 1000     |
| train/                |          |
|    alpha              | 0.991    |
|    divergence         | 2.5      |
------------------------------------
PreferenceCallback: session 1 at 5000 steps: 128 new labels
-------------------------
| time/ | |
|    total_timesteps | 1080 |
| train/ | |
|    alpha | 0.98 |
-------------------------
"""


def test_the_scalars_of_sb3_s_printed_tables_are_read_back_by_section_and_key():
    tables = log_tables(SB3_LOG.splitlines())
    assert tables == [
        {"preferences/labels": 128, "rollout/subtasks_completed": 0.25, "time/total_timesteps": 1000,
         "train/alpha": 0.991, "train/divergence": 2.5},
        {"time/total_timesteps": 1080, "train/alpha": 0.98},
    ]  # fmt: skip


def test_results_aggregate_into_the_table_plot_and_report(tmp_path, fake):
    docs = tmp_path / "docs" / "results.md"
    path = _run(tmp_path, fake, docs=docs)
    out = tmp_path / "results"
    png = out / "curves.png"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = aggregate(ResultsStore(out).results())
    final = {(row["task"], row["method"]): row["success"] for row in table}
    assert final == {
        ("m", "skip"): 1.0,
        ("m", "skip-no-feedback"): 0.0,
        ("m", "oracle"): 1.0,
        ("k", "skip"): 1.0,
        ("k", "skip-no-feedback"): 0.0,
        ("k", "oracle"): 1.0,
    }
    assert len((out / "results.csv").read_text().splitlines()) == 7
    assert len((out / "curves.csv").read_text().splitlines()) == 1 + 6 * 2  # 2 evaluations per 20k-step run
    text = path.read_text()
    assert "| m | SkiP | 1 | 20,000 | 1.00 +- 0.00 | 100% +- 0% |" in text
    assert "**20,000 env steps per run**" in text and "6 of 6 runs finished" in text and "--env-steps 20000" in text
    assert "Without feedback in extraction no task is solved**: solved 0 of 2" in text and "holds" in text
    assert docs.read_text().count("](../results/curves.png)") == 1
    # Environment steps, not agent steps: skill-space runs evaluate every 1,000 agent steps = 10,000 env steps.
    result = json.loads((out / "runs" / "skip__m__seed0" / "result.json").read_text())
    assert result["eval"]["env_steps"] == [10_000, 20_000]
    assert 0 < result["cpu_s"] < result["wall_s"] * 2, "the run's own CPU time (os.wait4), not its neighbours'"
    assert (out / "results.csv").read_text().splitlines()[0].endswith("wall_min,cpu_min")


def test_claims_are_checked_with_their_rules():
    def row(task, method, subtasks, success):
        return {"task": task, "method": method, "subtasks": subtasks, "success": success}

    tasks = ["m", "k", "mk", "kb", "mkb", "kbc"]
    table = [row(t, "skip", 1.0, 0.9) for t in tasks] + [row(t, "oracle", 1.0 if t != "kbc" else 3.0, 1.0) for t in tasks]
    table += [row(t, "skip-no-feedback", 0.0, 0.0) for t in tasks[:5]] + [row("kbc", "skip-no-feedback", 3.0, 0.9)]
    claims = dict(check_claims(table))
    assert claims["SkiP matches the SPiRL oracle on 5 of 6 tasks"].endswith("; holds")
    assert "kbc" not in claims["SkiP matches the SPiRL oracle on 5 of 6 tasks"].split("(")[1].split(";")[0]
    assert claims["Without feedback in extraction no task is solved"].endswith("does not hold")


def test_grid_commands_are_valid_sb3_skip_train_commands(tmp_path):
    parser = build_parser()
    profile = PROFILES["paper"]
    specs = build_grid(profile, tasks=["mkb"], seeds=[1], methods=list(METHODS))
    assert len(specs) == len(METHODS)
    assert "skip-true-reward" not in profile.methods  # the paper's figure has the oracle as its true-reward line
    for spec in specs:
        method = METHODS[spec.method]
        argv = train_command(spec, tmp_path / "zoo", "skills.pt" if method.skills else None, "data/ds")
        args, extra = parser.parse_known_args(argv)
        assert args.command == "train" and args.env == "KitchenMicrowaveKettleBottomBurner-v0"
        steps = int(extra[extra.index("-n") + 1])
        assert steps * method.steps_per_agent_step == profile.env_steps
        if method.reward != "true":
            assert args.label_budget == (method.labels or 1000 * method.label_factor)


def test_the_label_curve_spreads_each_budget_over_five_sessions_alone_and_with_each_addition(tmp_path):
    parser = build_parser()
    specs = build_grid(PROFILES["labels"])
    assert len(specs) == 20 * 3 * 3 and {s.task for s in specs} == {"m", "k", "mk"}
    assert {s.env_steps for s in specs} == {200_000} and {s.final_episodes for s in specs} == {50}
    budgets = {}
    for spec in specs:
        argv = train_command(spec, tmp_path / "zoo", None)
        args, extra = parser.parse_known_args(argv)
        budgets[spec.method] = (args.label_budget, args.query_batch)
        kind = spec.method.split("-")[0]
        assert (args.pseudo_labels, args.crop) == ((0.99, 2) if kind == "surf" else (None, None)), spec.method
        assert args.exploration_bonus == (0.05 if kind == "rune" else None), spec.method
        qpa = ("uniform", 10, 0.5) if kind == "qpa" else (None, None, None)
        assert (args.sampling, args.query_pool, args.hybrid_replay) == qpa, spec.method
    assert budgets["skip-l50"] == budgets["surf-l50"] == (50, 10) and budgets["skip-l400"] == (400, 80)
    # Five sessions of the batch cover the budget, four do not (200k env steps hold five).
    assert all(4 * batch < labels <= 5 * batch for labels, batch in budgets.values())
    # Its report names each method's own budget, not the profile's.
    text = results_markdown([], PROFILES["labels"], specs, [], "curves.png")
    assert "execution labels per run: 50, 100, 150, 200, 400 (each method's own)" in text and "1,000" not in text


def test_the_suite_runs_each_task_with_its_shipped_label_budget_unless_one_is_given(tmp_path):
    parser = build_parser()
    suite = PROFILES["suite"]
    shipped = {(s.method, s.task): (s.label_budget, s.query_batch) for s in build_grid(suite)}
    for method in ("skip", "skip-true-reward"):
        assert shipped[method, "m"] == (150, 30) and shipped[method, "k"] == shipped[method, "mk"] == (200, 40)
        assert shipped[method, "kb"] == shipped[method, "mkb"] == shipped[method, "kbc"] == (1000, 128)
    spec = next(s for s in build_grid(suite, tasks=["k"], methods=["skip"]))
    args, _ = parser.parse_known_args(train_command(spec, tmp_path / "zoo", None))
    assert (args.label_budget, args.query_batch) == (200, 40)
    # A given budget pins every run (a store made before a task's budget changed goes on with it) ...
    pinned = build_grid(suite, label_budget=1000, query_batch=128)
    cli = parser.parse_args(["benchmark", "--profile", "suite", "--label-budget", "1000", "--query-batch", "128"])
    assert (cli.label_budget, cli.query_batch) == (1000, 128)
    assert {(s.label_budget, s.query_batch) for s in pinned} == {(1000, 128)}
    # ... and a method's own budget (the label curve's) is kept; SkiP 3x triples the given one.
    assert {(s.label_budget, s.query_batch) for s in build_grid(PROFILES["labels"], methods=["skip-l50"], label_budget=999)} == {
        (50, 10)
    }
    assert {s.label_budget for s in build_grid(PROFILES["paper"], methods=["skip-3x"], tasks=["k"])} == {3000}
    text = results_markdown([], suite, build_grid(suite), [], "curves.png")
    assert (
        "execution labels per preference run as shipped (preferences.yml): 1,000 on kb, mkb, kbc; 200 on k, mk; 150 on m" in text
    )
    assert "1,000 execution labels per preference run" in results_markdown([], suite, pinned, [], "curves.png")


def test_bad_grid_input_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="Unknown method 'sac'"):
        build_grid(PROFILES["quick"], methods=["sac"])
    with pytest.raises(ValueError, match="Unknown task 'x'"):
        build_grid(PROFILES["quick"], tasks=["x"])
    with pytest.raises(ValueError, match="pass --dataset DIR"):
        prepare_skills(["none"], tmp_path, None)
    assert prepare_skills(["skip"], tmp_path, None) == {"skip": None}, "skip falls back to the embedded default"


def test_the_grid_runs_on_ray_one_task_per_run(tmp_path, fake):
    ray = pytest.importorskip("ray", reason="the optional Ray extra (pip install -e '.[ray]')")
    try:
        run_benchmark(
            "quick",
            tmp_path / "results",
            ray_address="local",
            skills_dir=fake["skills_dir"],
            tasks=["m"],
            env_steps=20_000,
            command=fake["command"],
            report=lambda line: None,
        )
    finally:
        ray.shutdown()
    assert len(_calls(fake)) == 3
    assert len(ResultsStore(tmp_path / "results").results()) == 3


def test_the_suite_runs_skip_on_six_tasks_with_the_true_reward_beside_it_and_evaluates_final_models(tmp_path, fake):
    suite = PROFILES["suite"]
    specs = build_grid(suite)
    assert {(s.method, s.task, s.seed) for s in specs} == {
        *(("skip", task, seed) for task in ("m", "k", "mk", "kb", "mkb", "kbc") for seed in (0, 1, 2)),
        *(("skip-true-reward", task, 0) for task in ("m", "k", "mk", "kb", "mkb", "kbc")),
    }
    assert {s.env_steps for s in specs} == {300_000} and {s.final_episodes for s in specs} == {50}
    assert len(build_grid(suite, seeds=[0, 1])) == 6 * 2 * 2  # --seeds applies to every method
    # A candidate default: its train arguments are part of every run's spec and command.
    candidate = ["-params", "time_limits_as_terminals:True"]
    path = run_benchmark(
        "suite",
        tmp_path / "results",
        workers=2,
        skills_dir=fake["skills_dir"],
        tasks=["m"],
        env_steps=20_000,
        train_args=candidate,
        command=fake["command"],
        report=lambda line: None,
    )
    trains = [c for c in _calls(fake) if c.startswith("train")]
    evaluations = [c for c in _calls(fake) if c.startswith("evaluate")]
    assert len(trains) == 4 and all(c.endswith("-params time_limits_as_terminals:True") for c in trains)
    assert len(evaluations) == 8 and sum("--deterministic" in c for c in evaluations) == 4
    assert all("--episodes 50" in c for c in evaluations)
    result = json.loads((tmp_path / "results" / "runs" / "skip__m__seed1" / "result.json").read_text())
    assert result["final_model"]["deterministic"]["mean_subtasks"] == 1.0
    assert result["final_model"]["stochastic"]["subtasks"] == [i % 2 for i in range(50)]
    text = path.read_text()
    assert "Final models (50 episodes each" in text
    assert (
        "| m | SkiP | 3 | 20,000 | 1.00 +- 0.00 | 1.00, 1.00, 1.00 | 100% +- 0% | 0.50 +- 0.00 | 0.50, 0.50, 0.50 | 50% +- 0% |"
        in text
    )
    assert "other settings" not in text
    assert "| m | SkiP skills, true reward | 1 |" in text
    assert "--train-args '-params time_limits_as_terminals:True'" in text
    # The same store with other train arguments is refused, not mixed.
    with pytest.raises(ValueError, match="other settings"):
        run_benchmark(
            "suite",
            tmp_path / "results",
            skills_dir=fake["skills_dir"],
            tasks=["m"],
            env_steps=20_000,
            command=fake["command"],
            report=lambda line: None,
        )


def test_a_run_made_by_hand_is_recorded_and_reported_with_its_own_settings(tmp_path):
    import importlib.util

    import numpy as np

    from sb3_skip.benchmark import write_report

    spec = importlib.util.spec_from_file_location("record_run", ROOT / "scripts" / "record_run.py")
    record_run = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(record_run)
    run = tmp_path / "sac" / "KitchenKettle-v0_1"
    run.mkdir(parents=True)
    t = np.array([1000, 2000])
    np.savez(run / "evaluations.npz", timesteps=t, results=np.array([[0.0], [1.0]]), successes=np.array([[0.0], [1.0]]))
    (run / "0.monitor.csv").write_text('#{"t_start": 0}\nr,l,t,is_success,subtasks_completed\n1.0,100,1,True,1\n')
    (run / "model.zip").write_bytes(b"not kept")
    store = tmp_path / "store"
    argv = ["--store", str(store), "--method", "skip", "--task", "k", "--seed", "0", "--env-steps", "20000"]
    assert record_run.main([*argv, "--run", str(run), "--labels", "64", "--final", "1.00,1.00", "0.90,0.90"]) == 0
    kept = store / "runs" / "skip__k__seed0"
    assert sorted(p.name for p in kept.iterdir()) == ["0.monitor.csv", "evaluations.npz", "result.json", "spec.json"]
    result = json.loads((kept / "result.json").read_text())
    assert result["eval"]["env_steps"] == [10_000, 20_000] and result["labels_used"] == 64
    assert result["wall_s"] is None  # not measured here: no made-up time
    assert result["final_model"]["stochastic"]["mean_subtasks"] == 0.9
    text = write_report(store, PROFILES["suite"], build_grid(PROFILES["suite"]), ["sb3-skip benchmark"]).read_text()
    assert (
        "Measured with other settings than this grid's (1 runs" in text
        and "skip__k__seed0 (env_steps 20000, label_budget 1000, query_batch 128)" in text
    )
    assert "| k | SkiP | 1 | 20,000 | 1.00 +- 0.00 | 1.00 | 100% +- 0% | 0.90 +- 0.00 | 0.90 | 90% +- 0% |" in text
    with pytest.raises(SystemExit):  # not a zoo run folder
        record_run.main([*argv, "--run", str(tmp_path)])
