"""The reward wrapper: learned reward from the first step, true reward in info only, newest model in every env."""

import numpy as np
import pytest
import torch as th
from fakes import FakeSkillEnv
from gymnasium import spaces

from sb3_skip.preferences.reward_model import RewardEnsemble
from sb3_skip.preferences.reward_wrapper import PreferenceRewardWrapper


def _perturbed(version, seed):
    model = RewardEnsemble(59, 10, seed=0)
    with th.no_grad():
        for p in model.members.parameters():
            p.add_(th.randn(p.shape, generator=th.Generator().manual_seed(seed)) * 0.1)
    model.version = version
    return model


def test_the_agent_gets_the_learned_reward_and_the_true_reward_only_goes_to_info():
    env = PreferenceRewardWrapper(FakeSkillEnv(speed=0.1), seed=0)
    initial = RewardEnsemble(59, 10, seed=0)  # the same random initial model, before any label
    obs, _ = env.reset(seed=0)
    true_rewards = []
    for t in range(6):
        action = np.full(10, 1.5 if t == 0 else 0.5, dtype=np.float32)  # out of the box at first: clipped
        before = obs
        obs, reward, terminated, truncated, info = env.step(action)
        # The RL reward is the ensemble mean minus 1 (the default reward_offset): never above 0.
        assert reward == pytest.approx(float(initial.predict(before, np.clip(action, -1, 1))) - 1.0, abs=1e-6)
        assert reward <= 0.0
        true_rewards.append(info["true_reward"])
        step = info["preference_step"]
        np.testing.assert_array_equal(step["obs"], before)
        np.testing.assert_array_equal(step["next_obs"], obs)
        assert step["skill"].max() <= 1.0 and step["reward_model_version"] == 0
        assert step["stage_after"] == info["subtasks_completed"]
        if terminated:
            break
    assert true_rewards[-1] == 1.0 and reward != 1.0  # the task reward stayed in info


def test_sb3_check_env_passes():
    from stable_baselines3.common.env_checker import check_env

    check_env(PreferenceRewardWrapper(FakeSkillEnv(speed=0.1)), warn=True)


def test_bad_spaces_are_refused():
    class DictObs(FakeSkillEnv):
        observation_space = spaces.Dict({"x": spaces.Box(-1, 1, (3,))})

    with pytest.raises(ValueError, match="flat Box observation space"):
        PreferenceRewardWrapper(DictObs())
    env = PreferenceRewardWrapper(FakeSkillEnv(speed=0.1))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(10))
    with pytest.raises(FileNotFoundError):
        env.reload_reward_model("/nonexistent/model.pt")


@pytest.mark.timeout(120)
def test_every_subprocess_env_uses_the_newest_model(tmp_path):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    path = tmp_path / "reward_model.pt"

    def make():
        # A forked child must not use the OpenMP pool the parent already started (it deadlocks).
        th.set_num_threads(1)
        return PreferenceRewardWrapper(FakeSkillEnv(speed=0.1), reward_model_path=path, seed=0)

    venv = SubprocVecEnv([make] * 2, start_method="fork")
    try:
        venv.seed(0)
        obs = venv.reset()
        actions = np.random.default_rng(0).uniform(-1, 1, (2, 10)).astype(np.float32)

        def check(model):
            nonlocal obs
            before = obs
            obs, rewards, _, _ = venv.step(actions)
            np.testing.assert_allclose(rewards, model.predict(before, actions) - 1.0, atol=1e-6)

        check(RewardEnsemble(59, 10, seed=0))  # no file yet: the seeded initial model in both processes
        assert venv.get_attr("reward_model_version") == [0, 0]
        first = _perturbed(1, seed=1)
        first.save(path, include_optimizer=False)
        assert venv.env_method("reload_reward_model", str(path)) == [1, 1]  # what the callback does
        check(first)
        check(first)
        # A newer file is also picked up at the next reset, without env_method (e.g. the evaluation env).
        second = _perturbed(2, seed=2)
        second.save(path, include_optimizer=False)
        assert venv.get_attr("reward_model_version") == [1, 1]
        obs = venv.reset()
        assert venv.get_attr("reward_model_version") == [2, 2]
        check(second)
    finally:
        venv.close()
