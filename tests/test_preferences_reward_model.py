"""The reward ensemble: Bradley-Terry gradients, equal answers, early stopping, predictions, files, errors."""

import numpy as np
import pytest
import torch as th

from sb3_skip.preferences.reward_model import PreferenceLabels, RewardEnsemble

OBS, SKILL, M = 6, 2, 5


def _segment(rng, shift=0.0):
    return rng.normal(size=(M, OBS)).astype(np.float32) + shift, rng.uniform(-1, 1, size=(M, SKILL)).astype(np.float32)


def _member_returns(model, obs, skills):
    with th.no_grad():
        return model.member_rewards(obs, skills).sum(-1).numpy()


def test_the_bradley_terry_gradient_moves_the_preferred_segments_reward_up():
    rng = np.random.default_rng(0)
    model = RewardEnsemble(OBS, SKILL, seed=0)
    obs0, skills0 = _segment(rng)
    obs1, skills1 = _segment(rng)
    before0 = _member_returns(model, obs0, skills0)
    before1 = _member_returns(model, obs1, skills1)
    # The loss's gradient with respect to the preferred segment's return is negative (descent raises it).
    returns = model.member_rewards(np.stack([obs0, obs1]), np.stack([skills0, skills1])).sum(-1)  # (members, 2)
    returns.retain_grad()
    logits = returns[:, 1] - returns[:, 0]
    th.nn.functional.binary_cross_entropy_with_logits(logits, th.ones(3), reduction="sum").backward()
    assert (returns.grad[:, 1] < 0).all() and (returns.grad[:, 0] > 0).all()
    model.optimizer.zero_grad()
    for _ in range(3):  # a few optimiser steps on the label "segment 1 preferred"
        model.optimizer.zero_grad()
        model.loss(obs0[None], skills0[None], obs1[None], skills1[None], [1.0]).backward()
        model.optimizer.step()
    after0 = _member_returns(model, obs0, skills0)
    after1 = _member_returns(model, obs1, skills1)
    assert (after1 > before1).all() and (after0 < before0).all()  # every member


def test_equal_answers_are_a_half_target_that_pulls_the_returns_together():
    rng = np.random.default_rng(1)
    model = RewardEnsemble(OBS, SKILL, hidden=32, seed=1)
    labels = PreferenceLabels(OBS, SKILL, M)
    pairs = [(_segment(rng, 0.0), _segment(rng, 2.0)) for _ in range(16)]
    for (o0, s0), (o1, s1) in pairs:
        labels.add(o0, s0, o1, s1, 0.5)
    result = model.train(labels, max_epochs=300, batch_size=16)
    assert np.isnan(result.accuracy) and result.epochs == 300  # no decisive label: no early stop
    arrays = labels.arrays()
    probabilities = model.preference_probabilities(arrays["obs0"], arrays["skills0"], arrays["obs1"], arrays["skills1"])
    np.testing.assert_allclose(probabilities, 0.5, atol=0.1)


@pytest.mark.slow
def test_training_stops_early_once_the_accuracy_exceeds_97_percent():
    rng = np.random.default_rng(2)
    model = RewardEnsemble(OBS, SKILL, seed=2)
    labels = PreferenceLabels(OBS, SKILL, M)
    for _ in range(200):  # the true reward is the first state entry
        (o0, s0), (o1, s1) = _segment(rng), _segment(rng)
        labels.add(o0, s0, o1, s1, float(o1[:, 0].sum() > o0[:, 0].sum()))
    result = model.train(labels, max_epochs=200, batch_size=128)
    assert result.accuracy > 0.97 and result.epochs < 200
    assert model.accuracy(labels) > 0.95


def test_predictions_are_the_ensemble_mean_for_any_batch_shape():
    model = RewardEnsemble(OBS, SKILL, seed=3)
    rng = np.random.default_rng(3)
    obs, skills = rng.normal(size=(4, 7, OBS)), rng.uniform(-1, 1, size=(4, 7, SKILL))
    mean = model.predict(obs, skills)
    assert mean.shape == (4, 7)
    with th.no_grad():
        np.testing.assert_allclose(mean, model.member_rewards(obs, skills).mean(0).numpy(), atol=1e-6)
    assert model.predict(obs[0, 0], skills[0, 0]).shape == ()
    assert np.abs(mean).max() < 1.0  # tanh output
    probabilities = model.preference_probabilities(obs[:2, :M], skills[:2, :M], obs[2:, :M], skills[2:, :M])
    assert probabilities.shape == (3, 2)


def test_the_same_seed_gives_the_same_networks_and_leaves_the_global_rng_alone():
    th.manual_seed(123)
    expected = th.rand(1)
    th.manual_seed(123)
    a, b, c = RewardEnsemble(OBS, SKILL, seed=7), RewardEnsemble(OBS, SKILL, seed=7), RewardEnsemble(OBS, SKILL, seed=8)
    assert th.rand(1) == expected
    x, z = np.ones((3, OBS)), np.zeros((3, SKILL))
    np.testing.assert_array_equal(a.predict(x, z), b.predict(x, z))
    assert not np.allclose(a.predict(x, z), c.predict(x, z))


def test_the_rl_reward_is_the_mean_plus_the_offset_never_above_0_by_default_and_the_offset_is_saved(tmp_path):
    x, z = np.random.default_rng(0).normal(size=(50, OBS)) * 3, np.ones((50, SKILL))
    model = RewardEnsemble(OBS, SKILL, seed=1)
    rewards = model.transition_rewards(x, z)
    np.testing.assert_allclose(rewards, model.predict(x, z) - 1.0, atol=1e-6)
    assert (rewards <= 0).all() and (model.predict(x, z) > -1).all()  # tanh members: mean - 1 in (-2, 0]
    shifted = RewardEnsemble(OBS, SKILL, seed=1, reward_offset=0.0)
    np.testing.assert_allclose(shifted.transition_rewards(x, z), model.predict(x, z), atol=1e-6)
    shifted.save(tmp_path / "m.pt")
    assert RewardEnsemble.load(tmp_path / "m.pt").reward_offset == 0.0
    model.save(tmp_path / "default.pt")
    assert RewardEnsemble.load(tmp_path / "default.pt").reward_offset == -1.0
    state = th.load(tmp_path / "default.pt", weights_only=False)
    del state["config"]["reward_offset"]  # a file from before the offset: it was used without one
    th.save(state, tmp_path / "old.pt")
    assert RewardEnsemble.load(tmp_path / "old.pt").reward_offset == 0.0
    with pytest.raises(ValueError, match="reward_offset must be a finite number"):
        RewardEnsemble(OBS, SKILL, reward_offset=float("nan"))


def test_save_and_load_round_trip_atomically(tmp_path):
    model = RewardEnsemble(OBS, SKILL, hidden=16, seed=4)
    model.version = 5
    path = tmp_path / "rm" / "model.pt"
    model.save(path)
    loaded = RewardEnsemble.load(path)
    x, z = np.ones((2, OBS)), np.ones((2, SKILL))
    np.testing.assert_array_equal(model.predict(x, z), loaded.predict(x, z))
    assert loaded.version == 5 and loaded.hidden == 16
    assert [p.name for p in path.parent.iterdir()] == ["model.pt"]  # no temporary file left


def test_bad_inputs_raise_clear_errors():
    model = RewardEnsemble(OBS, SKILL)
    with pytest.raises(ValueError, match="States must end in dimension 6"):
        model.predict(np.zeros((3, 5)), np.zeros((3, SKILL)))
    with pytest.raises(ValueError, match="Skills must end in dimension 2"):
        model.predict(np.zeros((3, OBS)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="same leading shape"):
        model.predict(np.zeros((3, OBS)), np.zeros((4, SKILL)))
    with pytest.raises(ValueError, match=r"batch, segment_length"):
        model.preference_probabilities(np.zeros((M, OBS)), np.zeros((M, SKILL)), np.zeros((M, OBS)), np.zeros((M, SKILL)))
    labels = PreferenceLabels(OBS, SKILL, M)
    with pytest.raises(ValueError, match="label must be one of"):
        labels.add(np.zeros((M, OBS)), np.zeros((M, SKILL)), np.zeros((M, OBS)), np.zeros((M, SKILL)), 0.7)
    with pytest.raises(ValueError, match=r"obs1 must have shape \(5, 6\)"):
        labels.add(np.zeros((M, OBS)), np.zeros((M, SKILL)), np.zeros((4, OBS)), np.zeros((M, SKILL)), 1)
    with pytest.raises(ValueError, match="without labels"):
        model.train(labels)
    with pytest.raises(ValueError, match="do not fit"):
        model.train(PreferenceLabels(OBS + 1, SKILL, M))
    with pytest.raises(ValueError, match="n_members >= 1"):
        RewardEnsemble(OBS, SKILL, n_members=0)


def test_labels_round_trip_through_their_state_dict():
    rng = np.random.default_rng(5)
    labels = PreferenceLabels(OBS, SKILL, M)
    for label in (0, 0.5, 1):
        (o0, s0), (o1, s1) = _segment(rng), _segment(rng)
        labels.add(o0, s0, o1, s1, label)
    copy = PreferenceLabels.from_state_dict(labels.state_dict())
    for key, value in labels.arrays().items():
        np.testing.assert_array_equal(copy.arrays()[key], value)
