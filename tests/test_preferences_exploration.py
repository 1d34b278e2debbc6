"""RUNE's exploration bonus and QPA's hybrid replay: the buffer adds the decayed disagreement of exactly the
sampled rows, and draws its recent share from the newest rows."""

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer

from sb3_skip.preferences.callback import relabel_replay_buffer
from sb3_skip.preferences.exploration import DISAGREEMENT_KEY, bonus_scale
from sb3_skip.preferences.replay import PreferenceReplayBuffer, as_preference_buffer
from sb3_skip.preferences.reward_model import RewardEnsemble

OBS = spaces.Box(-np.inf, np.inf, (4,), np.float32)
ACT = spaces.Box(-1.0, 1.0, (2,), np.float32)


def _fill(buffer, rows, rng, bonus=True):
    for i in range(rows):
        obs = np.full((buffer.n_envs, 4), float(i), np.float32) + np.arange(buffer.n_envs)[:, None] * 1000
        infos = [{DISAGREEMENT_KEY: 0.01 * (i + 1) + env} for env in range(buffer.n_envs)] if bonus else [{}] * buffer.n_envs
        buffer.add(
            obs, obs + 1, rng.uniform(-1, 1, (buffer.n_envs, 2)), -np.ones(buffer.n_envs) * i, np.zeros(buffer.n_envs), infos
        )


def test_the_bonus_decays_as_rune_schedules_it():
    assert bonus_scale(0.05, 1e-4, 0) == 0.05
    assert bonus_scale(0.05, 1e-4, 10_000) == pytest.approx(0.05 * np.exp(-1.0), rel=1e-3)
    assert bonus_scale(0.0, 1e-4, 5) == 0.0
    for initial, decay in ((-0.1, 1e-4), (0.05, 1.0), (0.05, -1e-3)):
        with pytest.raises(ValueError, match="beta_0 >= 0 and 0 <= decay < 1"):
            bonus_scale(initial, decay, 0)


def test_sampled_rewards_add_the_scaled_bonus_of_their_own_rows():
    rng = np.random.default_rng(0)
    buffer = PreferenceReplayBuffer(50, OBS, ACT, n_envs=2, track_bonus=True)
    _fill(buffer, 30, rng)
    plain = buffer.sample(200)
    row = plain.observations[:, 0].numpy() % 1000  # the row index is in the observation
    env = plain.observations[:, 0].numpy() // 1000
    np.testing.assert_allclose(plain.rewards.numpy()[:, 0], -row)  # scale 0: the learned reward alone
    assert len(set(env)) == 2
    buffer.bonus_scale = 0.5
    sample = buffer.sample(200)
    row, env = sample.observations[:, 0].numpy() % 1000, sample.observations[:, 0].numpy() // 1000
    np.testing.assert_allclose(sample.rewards.numpy()[:, 0], -row + 0.5 * (0.01 * (row + 1) + env), rtol=1e-5)
    np.testing.assert_allclose(sample.next_observations.numpy(), sample.observations.numpy() + 1)
    with pytest.raises(ValueError, match="record_disagreement=True"):
        _fill(buffer, 1, rng, bonus=False)


def test_a_buffer_becomes_a_bonus_buffer_with_its_content_and_relabels_its_bonuses():
    rng = np.random.default_rng(1)
    plain = ReplayBuffer(20, OBS, ACT, n_envs=2)  # 10 rows of 2 envs
    _fill(plain, 13, rng, bonus=False)  # wrapped around
    bonus = as_preference_buffer(plain, track_bonus=True)
    assert isinstance(bonus, PreferenceReplayBuffer) and as_preference_buffer(bonus) is bonus
    assert bonus.buffer_size == 10 and bonus.full and bonus.pos == plain.pos == 3
    assert np.array_equal(bonus.rewards, plain.rewards) and np.array_equal(bonus.observations, plain.observations)
    assert not bonus.bonuses.any()
    model = RewardEnsemble(4, 2, hidden=16, seed=0)
    assert relabel_replay_buffer(bonus, model, ACT) == 20
    # One pass gives both: the rewards are the plain relabel's, bit for bit.
    np.testing.assert_array_equal(bonus.rewards, model.transition_rewards(bonus.observations, bonus.actions))
    expected = model.disagreement(bonus.observations, bonus.actions)
    assert (expected > 0).all()
    np.testing.assert_allclose(bonus.bonuses, expected, rtol=1e-5)
    members = model.member_rewards(bonus.observations[:1], bonus.actions[:1]).detach().numpy()
    np.testing.assert_allclose(bonus.bonuses[:1], members.std(0), rtol=1e-5)  # the std over members


def test_hybrid_replay_draws_its_share_from_the_newest_rows():
    rng = np.random.default_rng(2)
    buffer = PreferenceReplayBuffer(100, OBS, ACT, recent_share=0.5, recent_steps=10)
    _fill(buffer, 130, rng, bonus=False)  # wrapped around: rows 120-129 are the newest
    np.random.seed(0)
    rows = buffer.sample(4000).observations[:, 0].numpy()
    newest = (rows >= 120).mean()
    assert 0.5 < newest < 0.56  # half the batch, plus the uniform half's own 10%
    assert rows.min() >= 30 and set(np.unique(rows[rows >= 120])) == set(range(120, 130))
    uniform = PreferenceReplayBuffer(100, OBS, ACT)
    _fill(uniform, 130, rng, bonus=False)
    assert (uniform.sample(4000).observations[:, 0].numpy() >= 120).mean() < 0.15
    with pytest.raises(ValueError, match="recent_share must be in"):
        PreferenceReplayBuffer(100, OBS, ACT, recent_share=1.5)
