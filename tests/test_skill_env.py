"""The skill env wrapper: env checkers, H atomic steps per skill, early stop, info, bad checkpoints."""

from dataclasses import fields

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from sb3_skip.envs import make_kitchen_task
from sb3_skip.skills import SkillCheckpoint, SkillModelConfig, StateNormalizer, build_model
from sb3_skip.skills.config import ExtractionConfig
from sb3_skip.wrappers import SkillEnv


@pytest.fixture(scope="module")
def skills():
    import torch as th

    th.manual_seed(0)
    config = SkillModelConfig(obs_dim=59, action_dim=9)
    model = build_model(config).eval()
    normalizer = StateNormalizer(mean=np.zeros(59), std=np.ones(59))
    return SkillCheckpoint(config, model, normalizer, latent_scale=np.full(10, 1.5))


class FakeKitchen(gym.Env):
    """Kitchen-sized spaces, trivial dynamics; counts its steps."""

    observation_space = spaces.Box(-np.inf, np.inf, (59,), np.float64)
    action_space = spaces.Box(-1.0, 1.0, (9,), np.float64)

    def __init__(self, episode_steps: int = 25):
        self.episode_steps = episode_steps

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        self.state = self.np_random.normal(size=59)
        return self.state.copy(), {}

    def step(self, action):
        self.t += 1
        self.state[:9] += 0.1 * np.asarray(action)
        return self.state.copy(), 1.0, False, self.t >= self.episode_steps, {"step_completions": []}


def test_sb3_check_env_passes_on_a_kitchen_sized_fake_env(skills):
    from stable_baselines3.common.env_checker import check_env

    check_env(SkillEnv(FakeKitchen(), skills), warn=True)


def test_gymnasium_check_env_passes_over_the_kitchen(skills):
    from gymnasium.utils.env_checker import check_env

    check_env(SkillEnv(make_kitchen_task("m"), skills), skip_render_check=True)


def test_one_skill_is_h_atomic_steps_and_stops_with_the_episode(skills):
    env = SkillEnv(FakeKitchen(episode_steps=25), skills)
    assert env.action_space.shape == (10,)
    obs, _ = env.reset(seed=0)
    rewards = []
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        rewards.append(reward)
        assert info["skill"]["states"].shape == (info["skill"]["steps"] + 1, 59)
        np.testing.assert_array_equal(info["skill"]["states"][-1], obs)
    assert rewards == [10.0, 10.0, 5.0] and truncated  # 25 atomic steps: 10 + 10 + 5
    np.testing.assert_allclose(np.abs(info["skill"]["z"]).max() <= 1.5, True)


def test_a_mismatched_checkpoint_is_refused_with_the_sizes(skills):
    class Small(FakeKitchen):
        observation_space = spaces.Box(-np.inf, np.inf, (30,), np.float64)

    with pytest.raises(ValueError, match=r"observation size \(30,\) != \(59,\)"):
        SkillEnv(Small(), skills)


def test_the_embedded_default_skills_run_in_the_kitchen():
    from sb3_skip.skills.defaults import default_skills_path

    checkpoint = SkillCheckpoint.load(default_skills_path())
    assert checkpoint.info["extraction"]["weighting"] == "skip"
    assert checkpoint.info["metrics"]["classifier_accuracy_unlabelled"] >= 0.95
    assert checkpoint.classifier.inputs == checkpoint.info["extraction"]["classifier_input"] == "actions"
    # It was made with every extraction default of today (a changed default needs a re-embedding).
    made = checkpoint.info["extraction"]
    defaults = ExtractionConfig(dataset=made["dataset"], out=made["out"])
    assert {f.name: made[f.name] for f in fields(defaults) if f.name in made and made[f.name] != getattr(defaults, f.name)} == {}
    assert checkpoint.config.prior_components == 7  # the mixture prior (one Gaussian before 2026-12-18)
    # Its prior was refitted on chained-order data with the skills frozen (its note says why).
    assert checkpoint.info["prior_refit"]["dataset_ids"] == ["kitchen-chained-large-v1"]
    env = SkillEnv(make_kitchen_task("m"))  # no checkpoint given: the embedded default
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.zeros(10, dtype=np.float32))
    assert info["skill"]["steps"] == 10 and info["skill"]["actions"].shape == (10, 9)
    assert np.abs(info["skill"]["states"][-1] - info["skill"]["states"][0]).max() > 1e-3  # the arm moved
