"""`sb3-skip train --reward preferences`: the zoo entry it resolves, a tiny run through RL Zoo, resume, errors."""

import os
import pickle
import re
import subprocess
import sys

import pytest
import yaml

from sb3_skip.zoo.train import resolve_config


def _entry(path):
    with open(path) as f:
        return next(iter(yaml.load(f, Loader=yaml.UnsafeLoader).values()))


def test_the_resolved_entry_adds_the_reward_wrapper_after_the_skill_env_and_the_callback(tmp_path):
    plain = _entry(resolve_config("sac", "KitchenMicrowave-v0", None, tmp_path))
    assert "PreferenceRewardWrapper" not in str(plain) and plain["callback"] == "sb3_skip.callbacks.TaskProgressCallback"
    entry = _entry(
        resolve_config(
            "sac",
            "KitchenMicrowaveKettle-v0",
            None,
            tmp_path,
            {"state_dir": tmp_path / "prefs", "teacher": "mistake", "label_budget": 300, "seed": 3},
        )
    )
    wrappers = [next(iter(w)) if isinstance(w, dict) else w for w in entry["env_wrapper"]]
    assert wrappers == ["sb3_skip.wrappers.skill_env.SkillEnv", "sb3_skip.preferences.reward_wrapper.PreferenceRewardWrapper"]
    wrapper = entry["env_wrapper"][1]["sb3_skip.preferences.reward_wrapper.PreferenceRewardWrapper"]
    assert entry["callback"][0] == "sb3_skip.callbacks.TaskProgressCallback"
    callback = entry["callback"][1]["sb3_skip.preferences.callback.PreferenceCallback"]
    assert callback["teacher"] == "mistake" and callback["label_budget"] == 300 and callback["seed"] == 3
    # mk's block of preferences.yml sets its batch; the flag's budget wins over the block's.
    assert callback["query_batch"] == 40 and callback["session_every"] == 3333 and callback["sampling"] == "disagreement"
    assert callback["subtasks"] == ["microwave", "kettle"] and callback["task"] == "KitchenMicrowaveKettle-v0"
    assert (
        wrapper["reward_model_path"] == callback["reward_model_path"] == str((tmp_path / "prefs" / "reward_model.pt").resolve())
    )
    for key, wrapper_key in (
        ("reward_seed", "seed"),
        ("hidden", "hidden"),
        ("n_layers", "n_layers"),
        ("n_members", "n_members"),
        ("reward_offset", "reward_offset"),
    ):
        assert callback[key] == wrapper[wrapper_key]
    assert wrapper["reward_offset"] == -1.0  # the packaged default: terminating at success pays
    from sb3_skip.preferences import PreferenceCallback

    PreferenceCallback(**callback)  # the zoo builds it from exactly these arguments
    assert callback["min_answers"] == 0
    human = _entry(
        resolve_config(
            "sac",
            "KitchenMicrowave-v0",
            None,
            tmp_path,
            {"state_dir": tmp_path / "h", "teacher": "human", "min_answers": 20, "answer_wait_timeout": 60.0},
        )
    )
    waiting = human["callback"][1]["sb3_skip.preferences.callback.PreferenceCallback"]
    assert waiting["min_answers"] == 20 and waiting["answer_wait_timeout"] == 60.0


@pytest.mark.parametrize(
    ("env_id", "shipped", "curve_method"),
    [
        ("KitchenMicrowave-v0", (150, 30), "skip-l150"),
        ("KitchenKettle-v0", (200, 40), "skip-l200"),
        ("KitchenMicrowaveKettle-v0", (200, 40), "skip-l200"),
        ("KitchenKettleBottomBurner-v0", (1000, 128), None),
        ("KitchenKettleBottomBurnerSlideCabinet-v0", (1000, 128), None),
    ],
)
def test_each_task_trains_with_its_shipped_label_budget_the_one_the_label_curve_measured(tmp_path, env_id, shipped, curve_method):
    from sb3_skip.benchmark.grid import METHODS

    def budget(reward, skill_space=True):
        algo = "sac" if skill_space else "atomic_sac"
        options = {"state_dir": tmp_path / f"{reward}-{algo}"}
        bc = None if skill_space else {"gradient_steps": 0}
        entry = _entry(resolve_config(algo, env_id, None, tmp_path, options, bc=bc, reward=reward))
        callback = next(iter(entry["callback"][-1].values()))
        return callback["label_budget"], callback["query_batch"]

    assert budget("preferences") == shipped
    # The env's block sets the budget of the sparse-reward ablation and the atomic baseline too, so they compare
    # at the same number of labels.
    assert budget("sparse") == budget("preferences", skill_space=False) == shipped
    if curve_method is not None:
        assert (METHODS[curve_method].labels, METHODS[curve_method].query_batch) == shipped


def test_preference_options_are_checked(tmp_path, capsys):
    from sb3_skip.cli.main import main

    assert main(["train", "--env", "KitchenMicrowave-v0", "--teacher", "mistake", "-f", str(tmp_path)]) == 2
    assert "--teacher apply only with --reward preferences" in capsys.readouterr().err
    assert main(["train", "--algo", "ppo", "--env", "KitchenMicrowave-v0", "--reward", "preferences", "-f", str(tmp_path)]) == 2
    assert "needs an off-policy algorithm" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "--env", "KitchenMicrowave-v0", "--reward", "preferences", "--teacher", "bob"])
    with pytest.raises(ValueError, match="Unknown preference settings"):
        resolve_config("sac", "KitchenMicrowave-v0", None, tmp_path, {"state_dir": tmp_path, "budget": 3})
    assert main(["train", "--env", "KitchenMicrowave-v0", "--pseudo-labels", "0.99", "-f", str(tmp_path)]) == 2
    assert "--pseudo-labels apply only with --reward preferences" in capsys.readouterr().err
    for flag in (["--pseudo-labels", "0.99"], ["--crop", "2"]):
        assert main(["train", "--env", "KitchenMicrowave-v0", "--reward", "sparse", *flag, "-f", str(tmp_path)]) == 2
        assert f"{flag[0]} apply only with --reward preferences" in capsys.readouterr().err
    surf = _entry(
        resolve_config(
            "sac",
            "KitchenMicrowave-v0",
            None,
            tmp_path,
            {"state_dir": tmp_path / "surf", "pseudo_label_threshold": 0.99, "crop": 2, "first_session": 100},
        )
    )
    callback = surf["callback"][1]["sb3_skip.preferences.callback.PreferenceCallback"]
    assert (callback["pseudo_label_threshold"], callback["crop"], callback["first_session"]) == (0.99, 2, 100)
    assert callback["unlabelled_ratio"] == 10 and callback["pseudo_label_weight"] == 1.0  # preferences.yml's
    rune = _entry(
        resolve_config("sac", "KitchenMicrowave-v0", None, tmp_path, {"state_dir": tmp_path / "rune", "exploration_bonus": 0.05})
    )
    wrapper = rune["env_wrapper"][1]["sb3_skip.preferences.reward_wrapper.PreferenceRewardWrapper"]
    callback = rune["callback"][1]["sb3_skip.preferences.callback.PreferenceCallback"]
    assert wrapper["record_disagreement"] and callback["exploration_bonus"] == 0.05
    assert not surf["env_wrapper"][1]["sb3_skip.preferences.reward_wrapper.PreferenceRewardWrapper"]["record_disagreement"]
    assert main(["train", "--env", "KitchenMicrowave-v0", "--reward", "sparse", "--exploration-bonus", "0.05"]) == 2
    assert "--exploration-bonus apply only with --reward preferences" in capsys.readouterr().err
    assert main(["train", "--env", "KitchenMicrowave-v0", "--reward", "sparse", "--hybrid-replay", "0.5"]) == 2
    assert "--hybrid-replay apply only with --reward preferences" in capsys.readouterr().err
    qpa = _entry(
        resolve_config(
            "sac",
            "KitchenMicrowave-v0",
            None,
            tmp_path,
            {"state_dir": tmp_path / "qpa", "hybrid_replay_share": 0.5, "max_episodes": 10, "sampling": "uniform"},
        )
    )
    callback = qpa["callback"][1]["sb3_skip.preferences.callback.PreferenceCallback"]
    assert (callback["hybrid_replay_share"], callback["hybrid_replay_steps"], callback["max_episodes"]) == (0.5, 200, 10)


def test_teacher_kwargs_reach_the_teacher_over_its_preset(tmp_path, capsys):
    from sb3_skip.cli.main import main
    from sb3_skip.preferences import PreferenceCallback, make_teacher

    options = {"state_dir": tmp_path / "p", "teacher": "mistake", "teacher_kwargs": {"eps_mistake": 0.3}}
    entry = _entry(resolve_config("sac", "KitchenMicrowave-v0", None, tmp_path, options))
    callback = entry["callback"][1]["sb3_skip.preferences.callback.PreferenceCallback"]
    assert callback["teacher_kwargs"] == {"eps_mistake": 0.3}
    built = PreferenceCallback(**callback)
    teacher = make_teacher(built.teacher_name, callback["subtasks"], **built.teacher_kwargs)
    assert teacher.eps_mistake == 0.3 and teacher.name == "mistake"
    # The CLI's list of noise keys (kept there so --help imports no teacher code) is the teacher's.
    import inspect

    from sb3_skip.cli.main import TEACHER_NOISE_KEYS, TEACHER_RULE_KEYS
    from sb3_skip.preferences.teachers import TEACHER_PRESETS, ScriptedPreferenceTeacher

    parameters = inspect.signature(ScriptedPreferenceTeacher).parameters
    assert set(TEACHER_NOISE_KEYS + TEACHER_RULE_KEYS) <= set(parameters)
    assert {key for preset in TEACHER_PRESETS.values() for key in preset} <= set(TEACHER_NOISE_KEYS)
    with pytest.raises(SystemExit):
        main(["train", "--env", "KitchenMicrowave-v0", "--reward", "preferences", "--teacher-kwargs", "eps:0.3"])
    assert "KEY one of eps_mistake" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["quickstart", "--teacher-kwargs", "eps_mistake:high"])
    assert "eps_mistake must be a number" in capsys.readouterr().err
    assert main(["train", "--env", "KitchenMicrowave-v0", "--teacher-kwargs", "beta:1", "-f", str(tmp_path)]) == 2
    assert "--teacher-kwargs apply only with --reward preferences" in capsys.readouterr().err
    sparse = {"state_dir": tmp_path / "s", "teacher_kwargs": {"beta": 1.0}}
    with pytest.raises(ValueError, match="Unknown sparse-reward settings"):
        resolve_config("sac", "KitchenMicrowave-v0", None, tmp_path, sparse, reward="sparse")


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_sb3_skip_train_learns_from_scripted_preferences_through_the_zoo_and_resumes(tmp_path):
    command = [
        sys.executable,
        "-m",
        "sb3_skip.cli.main",
        "train",
        "--algo",
        "sac",
        "--env",
        "KitchenMicrowave-v0",
        "--reward",
        "preferences",
        "--teacher",
        "scripted",
        "--label-budget",
        "8",
        "--query-batch",
        "4",
        "--session-every",
        "20",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
        "--eval-freq",
        "30",
        "--eval-episodes",
        "1",
        "-params",
        "learning_starts:20",
        "buffer_size:500",
        "batch_size:16",
    ]
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    result = subprocess.run([*command, "-n", "60"], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=280)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "session 2 at 40 steps: 4 new labels, 8 in all, 8/8 queries" in result.stdout
    assert "preferences/" in result.stdout and "reward_accuracy" in result.stdout
    run = tmp_path / "sac" / "KitchenMicrowave-v0_1"
    assert (run / "KitchenMicrowave-v0.zip").is_file() and (run / "evaluations.npz").is_file()
    # The zoo would choose a best model with the true reward: a preference run keeps the final one only.
    assert not (run / "best_model.zip").exists()
    config = (run / "KitchenMicrowave-v0" / "config.yml").read_text()
    assert "PreferenceRewardWrapper" in config and "PreferenceCallback" in config
    state_dir = tmp_path / "preferences" / "sac_KitchenMicrowave-v0_seed0"
    from sb3_skip.common.atomic import torch_load
    from sb3_skip.preferences import PreferenceStore

    state = torch_load(state_dir / "state.pt")
    assert len(state["labels"]["labels"]) == 8 and state["counters"]["queries_asked"] == 8
    store = PreferenceStore(state_dir / "preferences.db")
    assert store.counts() == {"open": 0, "answered": 8, "skipped": 0}
    query = store.answered_queries()[0]
    assert query.seg0.states.shape == (51, 59) and query.seg0.qpos.shape == (6, 30)  # enough to render a clip
    # Started again with the same folder and seed: the same labels and reward model, no budget left.
    again = subprocess.run([*command, "-n", "20"], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=280)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "resumed 8 labels, 2 sessions" in again.stdout
    assert store.counts()["answered"] == 8
    assert torch_load(state_dir / "state.pt")["reward_model"]["version"] == state["reward_model"]["version"]


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_a_continued_preference_run_counts_on_from_its_saved_agent_buffer_and_schedule(tmp_path):
    """``-i`` with a saved replay buffer continues a run: steps, buffer, labels and query schedule go on."""
    from stable_baselines3.common.save_util import load_from_zip_file

    from sb3_skip.common.atomic import torch_load

    command = [sys.executable, "-m", "sb3_skip.cli.main", "train", "--algo", "sac", "--env", "KitchenMicrowave-v0"]
    command += ["--reward", "preferences", "--teacher", "scripted", "--label-budget", "12", "--query-batch", "4"]
    command += ["--session-every", "20", "-f", str(tmp_path), "--seed", "0", "--eval-freq", "1000", "--save-replay-buffer"]
    command += ["-params", "learning_starts:20", "buffer_size:500", "batch_size:16"]
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    first = subprocess.run([*command, "-n", "50"], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=280)
    assert first.returncode == 0, first.stderr[-3000:]
    assert "session 3" not in first.stdout
    model = tmp_path / "sac" / "KitchenMicrowave-v0_1" / "KitchenMicrowave-v0.zip"
    more = ["-i", str(model), "-n", "30"]
    again = subprocess.run([*command, *more], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=280)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "Loading replay buffer" in again.stdout and "resumed 8 labels, 2 sessions" in again.stdout
    # The callback's own count goes on: its third session is due at 60 steps (it runs once the
    # unsaved pool of recent episodes has two again), and the agent's count goes on with it.
    session = re.search(r"session 3 at (\d+) steps: 4 new labels, 12 in all", again.stdout)
    assert session is not None and 60 <= int(session.group(1)) <= 80, again.stdout[-2000:]
    continued = tmp_path / "sac" / "KitchenMicrowave-v0_2"
    data, _, _ = load_from_zip_file(continued / "KitchenMicrowave-v0.zip")
    assert data["num_timesteps"] == 80
    with open(continued / "replay_buffer.pkl", "rb") as f:
        buffer = pickle.load(f)
    assert buffer.pos == 80  # the first part's 50 transitions kept, 30 added
    assert len(torch_load(tmp_path / "preferences" / "sac_KitchenMicrowave-v0_seed0" / "state.pt")["labels"]["labels"]) == 12


def test_quickstart_runs_the_skills_it_is_given(tmp_path, monkeypatch, capsys):
    import importlib

    from sb3_skip.cli.main import main

    zoo_train = importlib.import_module("sb3_skip.zoo.train")  # the module; sb3_skip.zoo.train is also the function
    assert main(["quickstart", "--skills", str(tmp_path / "missing.pt"), "-f", str(tmp_path / "logs")]) == 2
    assert f"No skill checkpoint at {tmp_path / 'missing.pt'}" in capsys.readouterr().err
    assert not (tmp_path / "logs").exists()

    class Trained(Exception):
        pass

    def fake_train(algo, env_id, skills, zoo_args, reward, preferences):
        raise Trained(skills)

    monkeypatch.setattr(zoo_train, "train", fake_train)
    for given in (None, "mine.pt"):
        with pytest.raises(Trained) as trained:
            main(["quickstart", "-f", str(tmp_path / "logs")] + (["--skills", given] if given else []))
        assert trained.value.args == (given,)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_quickstart_runs_skip_end_to_end_and_prints_labels_and_the_success_table(tmp_path):
    command = [
        sys.executable,
        "-m",
        "sb3_skip.cli.main",
        "quickstart",
        "-n",
        "40",
        "--label-budget",
        "14",
        "--eval-episodes",
        "1",
        "--episodes",
        "2",
        "-f",
        str(tmp_path / "logs"),
    ]
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=280)
    assert result.returncode == 0, result.stderr[-3000:]
    summary = result.stdout[result.stdout.index("SkiP quickstart:") :]
    labels = int(summary.split()[2])
    assert 2 <= labels <= 14, summary
    assert "; skills the embedded default;" in summary
    assert "| task | episodes | mean subtasks completed | task success | mean return |" in summary
    assert "\n| m | 2 |" in summary
    config = (tmp_path / "logs" / "sac" / "KitchenMicrowave-v0_1" / "KitchenMicrowave-v0" / "config.yml").read_text()
    assert "PreferenceRewardWrapper" in config and "learning_starts" in config


def test_a_learned_reward_on_a_subtask_list_scores_that_list(tmp_path):
    from sb3_skip.zoo.train import resolve_config, task_subtasks, zoo_env_kwargs

    kwargs = zoo_env_kwargs(["-n", "10", "--env-kwargs", "subtasks:['light switch']", "--seed", "0"])
    assert kwargs == {"subtasks": ["light switch"]}
    assert task_subtasks("KitchenTask-v0", kwargs) == ["light switch"]
    assert task_subtasks("KitchenTask-v0", {}) == ["microwave"]  # the generic env's own default
    assert task_subtasks("KitchenKettle-v0", {}) == ["kettle"]
    assert task_subtasks("CartPole-v1", kwargs) is None
    for reward in ("preferences", "sparse"):
        options = {"state_dir": tmp_path / reward}
        conf = resolve_config("sac", "KitchenTask-v0", None, tmp_path, options, reward=reward, env_kwargs=kwargs)
        text = conf.read_text()
        assert "- light switch" in text and "microwave" not in text
        assert "task: 'KitchenTask-v0: light switch'" in text
    with pytest.raises(ValueError, match="Unknown kitchen subtask"):
        resolve_config("sac", "KitchenTask-v0", None, tmp_path, {"state_dir": tmp_path}, env_kwargs={"subtasks": ["sink"]})


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_sb3_skip_train_learns_from_preferences_on_a_subtask_list(tmp_path):
    from sb3_skip.preferences import PreferenceStore
    from sb3_skip.preferences.teachers import make_teacher

    command = [
        sys.executable,
        "-m",
        "sb3_skip.cli.main",
        "train",
        "--algo",
        "sac",
        "--env",
        "KitchenTask-v0",
        "--env-kwargs",
        "subtasks:['light switch']",
        "max_episode_steps:100",  # episodes of 10 skills: 3 in the pool by the first session
        "--reward",
        "preferences",
        "--label-budget",
        "6",
        "--query-batch",
        "6",
        "-n",
        "40",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
        "--eval-freq",
        "1000",
        "-params",
        "learning_starts:30",
        "buffer_size:500",
        "batch_size:16",
    ]
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=280)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "6 new labels, 6 in all" in result.stdout
    store = PreferenceStore(tmp_path / "preferences" / "sac_KitchenTask-v0_seed0" / "preferences.db")
    assert [run["task"] for run in store.progress()] == ["KitchenTask-v0: light switch"]
    # Every answer is the scripted teacher's for the light switch.
    teacher = make_teacher("scripted", ["light switch"])
    answered = store.answered_queries()
    assert len(answered) == 6
    assert [q.label for q in answered] == [teacher.answer(q.seg0, q.seg1) for q in answered]
