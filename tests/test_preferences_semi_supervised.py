"""SURF's additions: pseudo-labels only above their threshold, crops that keep a pair's order, the pool in the loop."""

import numpy as np
import pytest
import torch as th
from torch import nn

from sb3_skip.preferences.reward_model import PreferenceLabels, RewardEnsemble
from sb3_skip.preferences.semi_supervised import SemiSupervision, UnlabelledPairs, crop_masks, pseudo_label_loss

OBS, SKILL, M = 6, 2, 5


class Segment:
    def __init__(self, obs, skills):
        self.obs, self.skills = obs, skills


def _segment(rng, first=None):
    obs = rng.normal(size=(M, OBS)).astype(np.float32)
    if first is not None:
        obs[:, 0] = first / M  # the segment's return under the first-entry reward
    return Segment(obs, rng.uniform(-1, 1, size=(M, SKILL)).astype(np.float32))


class FirstEntry(nn.Module):
    """A member whose reward is a state's first entry (so a pair's logit is known)."""

    def forward(self, x):
        return x[..., :1]


def _pool(pairs):
    pool = UnlabelledPairs(OBS, SKILL, M)
    pool.add_pairs(pairs)
    return {k: th.as_tensor(v) for k, v in pool.arrays().items()}


def test_a_pseudo_label_is_made_only_above_its_confidence_threshold():
    rng = np.random.default_rng(0)
    # Logits sum(seg1) - sum(seg0): 5 (p 0.993), -5 (0.007), 0.5 (0.62), 0 (0.5).
    returns = [(0.0, 5.0), (5.0, 0.0), (0.0, 0.5), (1.0, 1.0)]
    pool = _pool([(_segment(rng, a), _segment(rng, b)) for a, b in returns])
    rows = th.arange(4)
    loss = pseudo_label_loss(FirstEntry(), pool, rows, threshold=0.95, masks=None)
    bce = th.nn.functional.binary_cross_entropy_with_logits
    # Only the two confident pairs count, each with the label its prediction gives; the mean is over all four.
    expected = (bce(th.tensor(5.0), th.tensor(1.0)) + bce(th.tensor(-5.0), th.tensor(0.0))) / 4
    assert loss.item() == pytest.approx(expected.item(), rel=1e-5)
    # Below 0.62 the third pair joins (with label 1); above 0.993 none is left.
    looser = pseudo_label_loss(FirstEntry(), pool, rows, threshold=0.6, masks=None)
    assert looser.item() == pytest.approx((4 * expected + bce(th.tensor(0.5), th.tensor(1.0))).item() / 4, rel=1e-5)
    assert pseudo_label_loss(FirstEntry(), pool, rows, threshold=0.999, masks=None).item() == 0.0


def test_a_crop_keeps_the_pairs_order_and_one_window_length_per_pair():
    rng = np.random.default_rng(1)
    mask0, mask1 = crop_masks(2000, M, 2, rng)
    lengths = mask0.sum(1)
    assert np.array_equal(lengths, mask1.sum(1)) and set(lengths) == {3.0, 4.0, 5.0}
    for mask in (mask0, mask1):  # one contiguous window per row
        assert (np.abs(np.diff(mask, axis=1)).sum(1) <= 2).all()
    assert (mask0 != mask1).any(axis=1).mean() > 0.3  # each segment's start is its own
    full0, full1 = crop_masks(10, M, 0, rng)
    assert full0.all() and full1.all()
    with pytest.raises(ValueError, match="crop must be in"):
        crop_masks(10, M, M, rng)
    # Trained with crops, the model still prefers what the labels prefer (a swapped pair would invert it).
    labels = PreferenceLabels(OBS, SKILL, M)
    test = []
    for i in range(328):
        a, b = _segment(rng), _segment(rng)
        (
            test.append((a, b))
            if i >= 64
            else labels.add(a.obs, a.skills, b.obs, b.skills, float(b.obs[:, 0].sum() > a.obs[:, 0].sum()))
        )
    model = RewardEnsemble(OBS, SKILL, hidden=32, seed=0)
    model.train(labels, max_epochs=40, batch_size=64, rng=np.random.default_rng(0), semi=SemiSupervision(crop=2))
    p = model.preference_probabilities(*(np.stack([getattr(s, k) for s in segs]) for segs, k in _columns(test))).mean(0)
    truth = np.array([b.obs[:, 0].sum() > a.obs[:, 0].sum() for a, b in test])
    assert ((p > 0.5) == truth).mean() > 0.8


def _columns(pairs):
    first, second = [a for a, _ in pairs], [b for _, b in pairs]
    return [(first, "obs"), (first, "skills"), (second, "obs"), (second, "skills")]


def test_pseudo_labels_change_training_only_through_the_pool_and_refuse_an_empty_one():
    rng = np.random.default_rng(2)
    labels = PreferenceLabels(OBS, SKILL, M)
    for _ in range(16):
        a, b = _segment(rng, rng.normal(0, 5)), _segment(rng, rng.normal(0, 5))
        labels.add(a.obs, a.skills, b.obs, b.skills, float(b.obs[:, 0].sum() > a.obs[:, 0].sum()))
    pool = UnlabelledPairs(OBS, SKILL, M)
    pool.add_pairs([(_segment(rng, rng.normal(0, 5)), _segment(rng, rng.normal(0, 5))) for _ in range(200)])
    semi = SemiSupervision(threshold=0.6)

    def trained(**kwargs):
        model = RewardEnsemble(OBS, SKILL, hidden=32, seed=0)
        model.train(labels, max_epochs=30, batch_size=16, target_accuracy=1.01, rng=np.random.default_rng(0), **kwargs)
        return th.cat([p.detach().flatten() for p in model.members.parameters()])

    plain, again, pseudo = trained(), trained(semi=SemiSupervision()), trained(semi=semi, unlabelled=pool)
    assert th.equal(plain, again)  # everything off: plain Bradley-Terry, bit for bit
    assert not th.equal(plain, pseudo)  # the confident pooled pairs moved the weights
    with pytest.raises(ValueError, match="non-empty pool"):
        trained(semi=semi)
    with pytest.raises(ValueError, match="would cut every skill transition"):
        trained(semi=SemiSupervision(crop=M))


def test_bad_settings_and_the_pool_round_trip():
    for kwargs, message in (
        ({"threshold": 1.0}, "threshold must be in"),
        ({"threshold": 0.3}, "threshold must be in"),
        ({"weight": -1.0}, "weight must be >= 0"),
        ({"unlabelled_ratio": 0}, "unlabelled_ratio and batch_ratio"),
        ({"crop": -1}, "crop must be >= 0"),
    ):
        with pytest.raises(ValueError, match=message):
            SemiSupervision(**kwargs)
    rng = np.random.default_rng(3)
    pool = UnlabelledPairs(OBS, SKILL, M)
    pool.add_pairs([(_segment(rng), _segment(rng)) for _ in range(3)])
    again = UnlabelledPairs.from_state_dict(pool.state_dict())
    assert len(again) == 3 and all(np.array_equal(pool.arrays()[k], again.arrays()[k]) for k in pool.arrays())
    with pytest.raises(ValueError, match="must have shape"):
        pool.add_pairs([(Segment(np.zeros((M + 1, OBS)), np.zeros((M + 1, SKILL))), _segment(rng))])
