"""The paper's action-space baselines: Flat Prior (`--algo flat_sac`) and Atomic Preferences (`--algo atomic_sac`)."""

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import yaml
from stable_baselines3 import SAC
from test_skill_env import FakeKitchen

from sb3_skip.algos.behaviour_cloning import BehaviourCloningCallback, deterministic_action_mse, pretrain_actor
from sb3_skip.data.dataset import write_dataset
from sb3_skip.envs.episode import EpisodeRecord
from sb3_skip.preferences import PreferenceCallback, PreferenceRewardWrapper
from sb3_skip.zoo.train import resolve_config

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")
ENV = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _expert_action(observations: np.ndarray) -> np.ndarray:
    """A deterministic expert: a smooth function of the state."""
    return 0.6 * np.tanh(observations[:, :9] - 0.5 * observations[:, 9:18])


def _record(rng: np.random.Generator, source: str, steps: int = 40) -> EpisodeRecord:
    observations = rng.normal(0, 1, size=(steps + 1, 59))
    actions = _expert_action(observations[:-1]) if source == "expert" else rng.uniform(-1, 1, size=(steps, 9))
    return EpisodeRecord(
        observations=observations,
        actions=actions,
        rewards=np.zeros(steps),
        qpos=np.zeros((steps + 1, 30)),
        qvel=np.zeros((steps + 1, 29)),
        source=source,
        subtasks_attempted=["microwave"] if source == "expert" else [],
    )


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    rng = np.random.default_rng(0)
    records = [_record(rng, "expert") for _ in range(12)] + [_record(rng, "random") for _ in range(12)]
    return write_dataset(records, tmp_path_factory.mktemp("data") / "tiny-baselines-v0")


def _sac(env, **kwargs):
    return SAC("MlpPolicy", env, seed=0, policy_kwargs=dict(net_arch=[64, 64]), buffer_size=1000, batch_size=16, **kwargs)


@pytest.mark.slow
def test_behaviour_cloning_brings_the_deterministic_action_to_the_expert():
    th.manual_seed(0)
    rng = np.random.default_rng(0)
    observations = rng.normal(size=(512, 59)).astype(np.float32)
    actions = _expert_action(observations)
    model = _sac(FakeKitchen())
    result = pretrain_actor(model.policy, observations, actions, gradient_steps=600, batch_size=128, target_log_std=-2.0)
    assert result["mse_before"] > 0.05
    assert result["mse_after"] < result["mse_before"] / 10
    assert result["mse_after"] == pytest.approx(deterministic_action_mse(model.policy, observations, actions))
    predicted, _ = model.predict(observations, deterministic=True)  # SB3's own deterministic action
    assert np.mean((predicted - actions) ** 2) == pytest.approx(result["mse_after"], rel=1e-4)
    assert result["log_std"] == pytest.approx(-2.0, abs=0.2)
    with pytest.raises(ValueError, match="matching non-empty"):
        pretrain_actor(model.policy, observations, actions[:10], gradient_steps=1)


def test_the_callback_clones_only_the_expert_episodes_before_the_first_step(tiny_dataset, capsys):
    from sb3_skip.data.dataset import load_offline_dataset

    th.manual_seed(0)
    dataset = load_offline_dataset(tiny_dataset)
    expert_obs, expert_actions = dataset.transitions("expert")
    random_obs, random_actions = dataset.transitions("random")
    model = _sac(FakeKitchen(), learning_starts=1000)  # no SAC update in this short run
    before = deterministic_action_mse(model.policy, expert_obs, expert_actions)
    callback = BehaviourCloningCallback(str(tiny_dataset), gradient_steps=500, batch_size=128, seed=0)
    model.learn(20, callback=callback)
    after = deterministic_action_mse(model.policy, expert_obs, expert_actions)
    assert callback.result["mse_before"] == pytest.approx(before) and callback.result["mse_after"] == pytest.approx(after)
    assert after < before / 10
    assert deterministic_action_mse(model.policy, random_obs, random_actions) > 10 * after  # random actions not cloned
    assert "action MSE" in capsys.readouterr().out
    # A model that has trained already is not pre-trained again.
    weights = [p.clone() for p in model.actor.parameters()]
    model.learn(10, callback=BehaviourCloningCallback(str(tiny_dataset), gradient_steps=50), reset_num_timesteps=False)
    assert all(th.equal(a, b) for a, b in zip(weights, model.actor.parameters()))


@pytest.mark.slow
def test_atomic_preferences_label_50_step_segments_and_the_buffer_holds_the_learned_reward(tmp_path):
    import sb3_skip  # noqa: F401  (registers the kitchen ids)

    env = PreferenceRewardWrapper(
        gym.make("KitchenMicrowave-v0", max_episode_steps=40),
        reward_model_path=tmp_path / "reward_model.pt",
        hidden=32,
        n_layers=2,
    )
    assert env.action_space.shape == (9,) and env.reward_model.skill_dim == 9  # r(s, a) over the atomic action
    callback = PreferenceCallback(
        teacher="scripted",
        label_budget=12,
        query_batch=4,
        session_every=80,
        first_session=80,
        segment_length=10,
        max_epochs=20,
        state_dir=tmp_path,
        task="KitchenMicrowave-v0",
        hidden=32,
        n_layers=2,
        seed=0,
    )
    model = _sac(env, learning_starts=1000)  # SAC's updates are not what is tested here
    model.learn(300, callback=callback)
    assert callback.sessions == 3 and callback.queries_asked == 12 and callback.labels_used > 0
    assert callback.reward_model.version >= 1 and env.reward_model_version == callback.reward_model.version
    assert callback.labels.arrays()["obs0"].shape[1:] == (10, 59)  # segments of 10 atomic transitions
    buffer = model.replay_buffer
    rows = buffer.pos
    assert rows == 300
    learned = callback.reward_model.transition_rewards(buffer.observations[:rows, 0], buffer.actions[:rows, 0])
    np.testing.assert_allclose(buffer.rewards[:rows, 0], learned, rtol=1e-5, atol=1e-6)
    # The last stored transitions were rewarded by the env wrapper itself with the current model.
    obs, _ = env.reset(seed=1)
    action = env.action_space.sample()
    _, reward, _, _, info = env.step(action)
    assert reward == pytest.approx(float(callback.reward_model.transition_rewards(obs, action)), rel=1e-5)
    assert "true_reward" in info and info["preference_step"]["qpos_before"].shape == (30,)
    from sb3_skip.preferences import PreferenceStore

    query = PreferenceStore(tmp_path / "preferences.db").answered_queries()[0]
    assert query.seg0.skills.shape == (10, 9) and query.seg0.qpos.shape == (11, 30)  # renderable: every env step


def test_the_atomic_entries_resolve_without_the_skill_env(tmp_path, tiny_dataset):
    path = resolve_config(
        "atomic_sac",
        "KitchenKettle-v0",
        None,
        tmp_path,
        {"state_dir": tmp_path / "p"},
        {"dataset": str(tiny_dataset), "gradient_steps": 50},
    )
    with open(path) as f:
        entry = yaml.load(f, Loader=yaml.UnsafeLoader)["KitchenKettle-v0"]
    assert "SkillEnv" not in str(entry["env_wrapper"]) and "PreferenceRewardWrapper" in str(entry["env_wrapper"])
    callbacks = {next(iter(c)): c[next(iter(c))] for c in entry["callback"] if isinstance(c, dict)}
    bc = callbacks["sb3_skip.algos.behaviour_cloning.BehaviourCloningCallback"]
    assert bc["dataset"] == str(tiny_dataset.resolve()) and bc["gradient_steps"] == 50
    prefs = callbacks["sb3_skip.preferences.callback.PreferenceCallback"]
    assert prefs["segment_length"] == 50 and prefs["session_every"] == 33330  # env steps
    skill = resolve_config("sac", "KitchenKettle-v0", None, tmp_path, {"state_dir": tmp_path / "q"})
    with open(skill) as f:
        assert "segment_length: 5\n" in f.read()  # the skill-space default is unchanged


def _tiny_checkpoint(tmp_path, dataset, kind):
    from sb3_skip.skills import ExtractionConfig, extract_skills

    out = tmp_path / f"{kind}.pt"
    extract_skills(
        ExtractionConfig(
            dataset=str(dataset),
            out=str(out),
            kind=kind,
            expert_only=True,
            weighting="none",
            steps=20,
            batch_size=16,
            checkpoint_freq=10,
            log_freq=10,
            progress=False,
        )
    )
    return out


@pytest.mark.slow
def test_flat_sac_without_a_flat_prior_says_how_to_make_one(tmp_path, tiny_dataset, capsys):
    from sb3_skip.cli.main import main

    assert main(["train", "--algo", "flat_sac", "--env", "KitchenMicrowave-v0", "-f", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "needs a flat behaviour-prior checkpoint" in err and "sb3-skip extract --model flat --expert-only" in err
    skills = _tiny_checkpoint(tmp_path, tiny_dataset, "skills")
    assert (
        main(["train", "--algo", "flat_sac", "--env", "KitchenMicrowave-v0", "--skills", str(skills), "-f", str(tmp_path)]) == 2
    )
    assert "is a skills checkpoint" in capsys.readouterr().err
    assert (
        main(["train", "--algo", "sac", "--env", "KitchenMicrowave-v0", "--bc-dataset", str(tiny_dataset), "-f", str(tmp_path)])
        == 2
    )
    assert "apply to algorithms pre-trained by behaviour cloning" in capsys.readouterr().err
    assert (
        main(["train", "--algo", "atomic_sac", "--env", "KitchenMicrowave-v0", "--reward", "preferences", "-f", str(tmp_path)])
        == 2
    )
    assert "pass --bc-dataset" in capsys.readouterr().err
    assert (
        main(
            [
                "train",
                "--algo",
                "atomic_sac",
                "--env",
                "KitchenMicrowave-v0",
                "--bc-dataset",
                str(tmp_path / "none"),
                "-f",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert "No dataset" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_sb3_skip_train_runs_the_flat_prior_baseline_through_the_zoo(tmp_path, tiny_dataset):
    flat = _tiny_checkpoint(tmp_path, tiny_dataset, "flat")
    command = [
        sys.executable,
        "-m",
        "sb3_skip.cli.main",
        "train",
        "--algo",
        "flat_sac",
        "--env",
        "KitchenMicrowave-v0",
        "--skills",
        str(flat),
        "-n",
        "300",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
        "--eval-freq",
        "-1",
        "-params",
        "learning_starts:100",
        "buffer_size:1000",
        "batch_size:16",
    ]
    result = subprocess.run(command, capture_output=True, text=True, env=ENV, cwd=tmp_path, timeout=280)
    assert result.returncode == 0, result.stderr[-3000:]
    run = tmp_path / "flat_sac" / "KitchenMicrowave-v0_1"
    for name in ("KitchenMicrowave-v0.zip", "0.monitor.csv", "KitchenMicrowave-v0/config.yml"):
        assert (run / name).is_file(), name
    config = (run / "KitchenMicrowave-v0" / "config.yml").read_text()
    assert "SkillEnv" not in config and str(flat) in config
    from sb3_skip.algos import PriorSAC

    model = PriorSAC.load(run / "KitchenMicrowave-v0.zip")
    assert model.num_timesteps == 300 and model.action_space.shape == (9,)  # env steps, atomic actions
    assert model.policy.prior_spec["kind"] == "flat" and model.target_divergence == 1.0


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_sb3_skip_train_runs_the_atomic_preferences_baseline_through_the_zoo(tmp_path, tiny_dataset):
    command = [
        sys.executable,
        "-m",
        "sb3_skip.cli.main",
        "train",
        "--algo",
        "atomic_sac",
        "--env",
        "KitchenMicrowave-v0",
        "--reward",
        "preferences",
        "--teacher",
        "scripted",
        "--label-budget",
        "4",
        "--query-batch",
        "4",
        "--session-every",
        "100",
        "--bc-dataset",
        str(tiny_dataset),
        "--bc-steps",
        "200",
        "-n",
        "300",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
        "--eval-freq",
        "-1",
        "--env-kwargs",
        "max_episode_steps:50",
        "-params",
        "learning_starts:200",
        "buffer_size:1000",
        "batch_size:16",
    ]
    result = subprocess.run(command, capture_output=True, text=True, env=ENV, cwd=tmp_path, timeout=280)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "BehaviourCloningCallback: 200 steps on 480 expert transitions" in result.stdout
    assert "session 1 at 200 steps: 4 new labels" in result.stdout
    run = tmp_path / "atomic_sac" / "KitchenMicrowave-v0_1"
    assert (run / "KitchenMicrowave-v0.zip").is_file()
    model = SAC.load(run / "KitchenMicrowave-v0.zip")
    assert model.num_timesteps == 300 and model.action_space.shape == (9,)
