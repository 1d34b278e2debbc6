"""The sparse-reward ablation: classifier, sparse reward (prefix rule), relabelling, no leak, resume, zoo run."""

import os
import subprocess
import sys

import numpy as np
import pytest
import torch as th
import yaml
from fakes import FakeSkillEnv
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import configure
from test_preferences_callback import NET

from sb3_skip.common.atomic import torch_load
from sb3_skip.feedback.state_store import StateQueryStore
from sb3_skip.preferences.callback import PreferenceCallback, relabel_replay_buffer
from sb3_skip.preferences.sparse_reward import SparseRewardCallback, SparseRewardWrapper
from sb3_skip.preferences.subtask_classifier import SubtaskClassifier, SubtaskLabels

OBS = 6
#: A faster learning rate than the runs' keeps these trainings to seconds.
FAST = {"learning_rate": 3e-3, **NET}


def _stages(x):
    """Hand-made truth: subtask 1 is done when x0 > 0, subtask 2 when x1 > 0; prefix rule."""
    first = x[..., 0] > 0
    return first.astype(int) + (first & (x[..., 1] > 0)).astype(int)


def _states(rng, n, positive_share=None):
    x = rng.normal(size=(n, OBS)).astype(np.float32)
    if positive_share is not None:  # mostly incomplete states, as in a real query pool
        x[:, 0] = np.where(rng.random(n) < positive_share, np.abs(x[:, 0]), -np.abs(x[:, 0]))
    return x


def _labels(x):
    labels = SubtaskLabels(OBS, 2)
    for obs, stage in zip(x, _stages(x)):
        labels.add(obs, stage)
    return labels


@pytest.fixture(scope="module")
def classifier():
    model = SubtaskClassifier(OBS, 2, seed=0, **FAST)
    result = model.train(
        _labels(_states(np.random.default_rng(0), 400)), max_epochs=150, batch_size=64, rng=np.random.default_rng(0)
    )
    assert result.accuracy > 0.97 and result.epochs < 150
    return model


def test_the_classifier_separates_complete_from_incomplete_states(classifier):
    rng = np.random.default_rng(1)
    untrained = SubtaskClassifier(OBS, 2, seed=0, **NET)
    test = _states(rng, 500)
    assert (untrained.stages(test) == 0).all()  # before any label: nothing counts as completed
    assert classifier.accuracy(_labels(test)) > 0.9
    assert (classifier.stages(test) == _stages(test)).mean() > 0.9
    # With few positives, the balanced loss and early stop still learn them (an all-"incomplete"
    # classifier would be 95% accurate).
    rare = SubtaskClassifier(OBS, 2, seed=1, **FAST)
    rare.train(_labels(_states(rng, 400, positive_share=0.05)), max_epochs=150, batch_size=64, rng=np.random.default_rng(1))
    positives = test[_stages(test) > 0]
    assert (rare.stages(positives) > 0).mean() > 0.8
    assert (rare.stages(test[_stages(test) == 0]) == 0).mean() > 0.8


def _trajectory(rng, x0, x1):
    x = rng.normal(size=(len(x0), OBS)).astype(np.float32)
    x[:, 0], x[:, 1] = x0, x1
    return x


def test_the_reward_is_one_exactly_on_the_transition_that_completes_a_subtask(classifier):
    rng = np.random.default_rng(2)
    states = _trajectory(rng, [-1.5, -1.5, 1.5, 1.5, 1.5, 1.5], [-1.5, -1.5, -1.5, -1.5, 1.5, 1.5])  # stages 0 0 1 1 2 2
    skills = np.zeros((5, 10))
    rewards = classifier.transition_rewards(states[:-1], skills, states[1:])
    np.testing.assert_array_equal(rewards, [0, 1, 0, 1, 0])
    # Prefix rule: subtask 2's state first counts for nothing; once subtask 1 is done both count.
    early = _trajectory(rng, [-1.5, -1.5, -1.5, 1.5], [-1.5, 1.5, 1.5, 1.5])  # stages 0 0 0 2
    np.testing.assert_array_equal(classifier.transition_rewards(early[:-1], skills[:3], early[1:]), [0, 0, 2])
    # Losing a subtask is not punished (the true reward is never negative either).
    back = _trajectory(rng, [1.5, -1.5], [-1.5, -1.5])
    np.testing.assert_array_equal(classifier.transition_rewards(back[:1], skills[:1], back[1:]), [0])


def test_relabel_writes_the_sparse_reward_in_every_valid_row_wrapped_part_included(classifier):
    rng = np.random.default_rng(3)
    obs_space = spaces.Box(-np.inf, np.inf, (OBS,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    buffer = ReplayBuffer(10, obs_space, action_space, n_envs=2)  # 5 rows of 2 envs
    expected = []
    for t in range(7):  # 7 > 5 rows: rows 0-1 were overwritten after wrapping around
        obs = _trajectory(rng, [-1.5, -1.5], [-1.5, -1.5])
        # env 0 completes subtask 1 on odd steps; env 1 never completes anything
        next_obs = _trajectory(rng, [1.5 if t % 2 else -1.5, -1.5], [-1.5, -1.5])
        buffer.add(obs, next_obs, rng.uniform(-1, 1, (2, 2)), np.full(2, -99.0), np.zeros(2), [{}, {}])
        expected.append([float(t % 2), 0.0])
    assert relabel_replay_buffer(buffer, classifier, action_space) == 10
    rows = [5, 6, 2, 3, 4]  # the step stored in each row
    np.testing.assert_array_equal(buffer.rewards, np.asarray(expected)[rows])


class SnapSkillEnv(FakeSkillEnv):
    """The fake skill env whose microwave snaps wide open once opened (the completed state is distinct, as in the kitchen)."""

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        if self.stage == 1:
            self.state[31] = obs[31] = -1.2
        return obs, reward, terminated, truncated, info


def _env(state_dir):
    return SparseRewardWrapper(SnapSkillEnv(), n_subtasks=1, reward_model_path=state_dir / "reward_model.pt", seed=0, **NET)


def _agent(state_dir, env=None, buffer_size=60, seed=0):
    model = SAC(
        "MlpPolicy",
        env or _env(state_dir),
        buffer_size=buffer_size,
        learning_starts=20,
        batch_size=16,
        policy_kwargs={"net_arch": [32, 32]},
        seed=seed,
        device="cpu",
    )
    model.set_logger(configure(str(state_dir / "log"), ["csv"]))
    return model


def _callback(state_dir, **kwargs):
    settings = dict(
        teacher="scripted",
        label_budget=40,
        query_batch=10,
        session_every=30,
        first_session=20,
        max_epochs=100,
        subtasks="m",
        task="fake",
        state_dir=state_dir,
        seed=0,
        **FAST,
    )
    settings.update(kwargs)
    return SparseRewardCallback(**settings)


def _stored_and_learned(model, classifier):
    buffer = model.replay_buffer
    rows = buffer.buffer_size if buffer.full else buffer.pos
    obs, next_obs = buffer.observations[:rows], buffer.next_observations[:rows]
    return buffer.rewards[:rows], classifier.transition_rewards(obs, None, next_obs)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_sessions_learn_the_sparse_reward_and_no_true_reward_reaches_the_buffer(tmp_path):
    model = _agent(tmp_path)
    callback = _callback(tmp_path)
    model.learn(19, callback=callback)  # before the first session
    true_rewards = callback.buffer.transitions()["true_rewards"]
    assert true_rewards.sum() >= 1  # some episodes opened the "microwave" ...
    assert (model.replay_buffer.rewards[: model.replay_buffer.pos] == 0).all()  # ... the agent saw nothing of it
    model.learn(131, callback=callback, reset_num_timesteps=False)
    assert callback.sessions >= 4 and callback.labels_used == callback.queries_asked == 40
    assert callback.reward_model.version >= 1
    assert model.get_env().get_attr("reward_model_version") == [callback.reward_model.version]
    assert model.replay_buffer.full  # 150 steps in a 60-row buffer: wrapped around
    stored, learned = _stored_and_learned(model, callback.reward_model)
    np.testing.assert_array_equal(stored, learned)  # relabelled rows and rows stored since alike
    # The learned reward is the true one on the recent episodes (and no row holds anything else).
    data = callback.buffer.transitions()
    learned_recent = callback.reward_model.transition_rewards(data["obs"], None, data["next_obs"])
    assert (learned_recent == data["true_rewards"]).mean() > 0.9 and data["true_rewards"].sum() > 0
    assert callback.true_reward_correlation()["true_stage_accuracy"] > 0.9
    # Every query and answer is in the store; the answers are the recorded stages.
    answers = StateQueryStore(tmp_path / "preferences.db").state_answers()
    assert len(answers) == 40 and len({a["key"] for a in answers}) == 40
    assert StateQueryStore(tmp_path / "preferences.db").counts() == {"open": 0, "answered": 40, "skipped": 0}
    assert all(a["stage"] == a["meta"]["true_stage"] and a["annotator"] == "scripted" for a in answers)
    assert sum(a["stage"] for a in answers) > 0  # the end-of-episode share brings positives
    np.testing.assert_array_equal(np.stack([a["obs"] for a in answers]), callback.labels.arrays()["obs"])
    columns = open(tmp_path / "log" / "progress.csv").readline().strip().split(",")
    for key in (
        "sparse_reward/labels",
        "sparse_reward/reward_accuracy",
        "sparse_reward/true_stage_accuracy",
        "sparse_reward/relabelled",
    ):
        assert key in columns, key


@pytest.mark.timeout(300)
def test_a_new_process_resumes_the_labels_and_classifier_and_a_preference_run_is_refused(tmp_path):
    first = _callback(tmp_path, label_budget=20)
    _agent(tmp_path, buffer_size=500).learn(55, callback=first)  # sessions at 20 and 50
    resumed = _callback(tmp_path, label_budget=20, seed=123)
    resumed.init_callback(_agent(tmp_path, buffer_size=500, seed=1))
    assert resumed.resumed and resumed.sessions == first.sessions == 2 and resumed.queries_asked == 20
    for key, value in first.labels.arrays().items():
        np.testing.assert_array_equal(resumed.labels.arrays()[key], value)
    for a, b in zip(first.reward_model.members.parameters(), resumed.reward_model.members.parameters()):
        assert th.equal(a, b)
    assert resumed.asked == first.asked and resumed.reward_model.version == first.reward_model.version
    with pytest.raises(ValueError, match="other preference settings"):
        PreferenceCallback(subtasks="m", state_dir=tmp_path, **NET).init_callback(_agent(tmp_path))


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_two_subprocess_envs_share_each_new_classifier_and_the_buffer_matches_it(tmp_path):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    def make():
        th.set_num_threads(1)  # a forked child must not use the parent's OpenMP pool
        return _env(tmp_path)

    venv = SubprocVecEnv([make] * 2, start_method="fork")
    try:
        model = _agent(tmp_path, env=venv, buffer_size=80)
        callback = _callback(tmp_path, session_every=20)
        model.learn(120, callback=callback)  # 60 rows of 2 envs in a 40-row buffer: wrapped around
        assert model.replay_buffer.full and callback.reward_model.version >= 2
        assert venv.get_attr("reward_model_version") == [callback.reward_model.version] * 2
        stored, learned = _stored_and_learned(model, callback.reward_model)
        np.testing.assert_array_equal(stored, learned)
    finally:
        venv.close()


def test_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="valid teachers are"):
        SparseRewardCallback(teacher="mistake")
    with pytest.raises(ValueError, match="end_share"):
        SparseRewardCallback(end_share=1.5)
    # The preference reward's offset has no meaning for a completion count: refused, not ignored.
    with pytest.raises(ValueError, match="reward_offset"):
        SparseRewardCallback(reward_offset=-1.0)
    with pytest.raises(ValueError, match="takes no reward_offset"):
        SparseRewardWrapper(SnapSkillEnv(), n_subtasks=1, reward_offset=-1.0)
    labels = SubtaskLabels(OBS, 2)
    with pytest.raises(ValueError, match="integer in"):
        labels.add(np.zeros(OBS), 3)
    with pytest.raises(ValueError, match="do not fit"):
        SubtaskClassifier(OBS, 3).train(labels)
    with pytest.raises(ValueError, match="n_subtasks mismatch"):
        SubtaskClassifier(OBS, 3).load_state_dict(SubtaskClassifier(OBS, 2).state_dict())
    model = _agent(tmp_path, env=FakeSkillEnv())
    with pytest.raises(RuntimeError, match="SparseRewardWrapper"):
        model.learn(5, callback=_callback(tmp_path))


def _entry(path):
    with open(path) as f:
        return next(iter(yaml.load(f, Loader=yaml.UnsafeLoader).values()))


def test_the_zoo_entry_adds_the_sparse_wrapper_and_callback_and_options_are_checked(tmp_path, capsys):
    from sb3_skip.cli.main import main
    from sb3_skip.zoo.train import resolve_config

    entry = _entry(
        resolve_config(
            "sac",
            "KitchenMicrowaveKettle-v0",
            None,
            tmp_path,
            {"state_dir": tmp_path / "s", "label_budget": 300, "seed": 3},
            reward="sparse",
        )
    )
    wrappers = [next(iter(w)) if isinstance(w, dict) else w for w in entry["env_wrapper"]]
    assert wrappers == ["sb3_skip.wrappers.skill_env.SkillEnv", "sb3_skip.preferences.sparse_reward.SparseRewardWrapper"]
    wrapper = entry["env_wrapper"][1]["sb3_skip.preferences.sparse_reward.SparseRewardWrapper"]
    callback = entry["callback"][1]["sb3_skip.preferences.sparse_reward.SparseRewardCallback"]
    assert callback["label_budget"] == 300 and callback["seed"] == 3 and callback["teacher"] == "scripted"
    # mk's block of preferences.yml sets the sessions of 40 for every learned reward; the budget is the option's.
    assert callback["query_batch"] == 40 and callback["session_every"] == 3333 and callback["end_share"] == 0.5
    assert wrapper["n_subtasks"] == 2 and callback["subtasks"] == ["microwave", "kettle"]
    assert wrapper["reward_model_path"] == callback["reward_model_path"]
    SparseRewardCallback(**callback)  # the zoo builds it from exactly these arguments
    for flags, message in (
        (["--sampling", "uniform"], "--sampling apply only with --reward preferences"),
        (["--teacher", "mistake"], "valid teachers are"),
    ):
        assert main(["train", "--env", "KitchenMicrowave-v0", "--reward", "sparse", *flags, "-f", str(tmp_path)]) == 2
        assert message in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_sb3_skip_train_reward_sparse_runs_through_the_zoo(tmp_path):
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
        "sparse",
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
        "-n",
        "60",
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
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=280)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "SparseRewardCallback: session 2 at 40 steps: 4 new labels, 8 in all, 8/8 queries" in result.stdout
    assert "sparse_reward/" in result.stdout and "true_stage_accuracy" in result.stdout
    run, state_dir = tmp_path / "sac" / "KitchenMicrowave-v0_1", tmp_path / "sparse_reward" / "sac_KitchenMicrowave-v0_seed0"
    outputs = ["KitchenMicrowave-v0.zip", "evaluations.npz", "KitchenMicrowave-v0/config.yml"]
    assert all((run / name).is_file() for name in outputs), sorted(p.name for p in run.rglob("*"))
    assert "SparseRewardWrapper" in (run / outputs[2]).read_text()
    state = torch_load(state_dir / "state.pt")  # the 8 labels in the resumable state and in the store
    assert len(state["labels"]["stages"]) == state["counters"]["queries_asked"] == 8
    assert [a["stage"] for a in StateQueryStore(state_dir / "preferences.db").state_answers()] == list(state["labels"]["stages"])
