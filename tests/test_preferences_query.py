"""Query selection: disagreement and entropy scores, top-of-pool selection, uniform pairs, segment buffer."""

import numpy as np
import pytest

from sb3_skip.feedback.segment import Episode
from sb3_skip.preferences.query import disagreement_scores, entropy_scores, score_pairs, select_queries, top_pairs
from sb3_skip.preferences.reward_model import RewardEnsemble
from sb3_skip.preferences.segments import SegmentBuffer


def _episode(episode_id, length, obs_dim=4, skill_dim=2, seed=0):
    rng = np.random.default_rng(seed)
    steps = []
    for t in range(length):
        steps.append(
            {
                "obs": rng.normal(size=obs_dim),
                "next_obs": rng.normal(size=obs_dim),
                "skill": rng.uniform(-1, 1, skill_dim),
                "true_reward": float(t == length - 1),
                "stage_before": 0,
                "stage_after": int(t == length - 1),
            }
        )
    for t in range(length - 1):  # consecutive: the next state is the following step's state
        steps[t]["next_obs"] = steps[t + 1]["obs"]
    return Episode.from_transitions(episode_id, steps)


class StubEnsemble:
    """Three members; on pair i they predict ``table[:, i]`` (pairs are told apart by segment 0's first entry)."""

    def __init__(self, table):
        self.table = np.asarray(table)

    def preference_probabilities(self, obs0, skills0, obs1, skills1):
        return self.table[:, np.asarray(obs0)[:, 0, 0].astype(int)]


def test_disagreement_is_the_std_over_members_and_entropy_the_mean_member_entropy():
    p = np.array([[0.5, 0.9, 0.1, 0.99], [0.5, 0.1, 0.1, 0.99], [0.5, 0.5, 0.1, 0.99]])
    np.testing.assert_allclose(disagreement_scores(p), p.std(axis=0))
    assert np.argmax(disagreement_scores(p)) == 1
    h = entropy_scores(p)
    assert np.argmax(h) == 0 and h[0] == pytest.approx(np.log(2))
    assert h[3] < h[2] < h[1]
    with pytest.raises(ValueError, match="n_members, n_pairs"):
        disagreement_scores(np.zeros(3))


def test_disagreement_sampling_picks_the_pairs_the_members_disagree_on_most():
    buffer = SegmentBuffer(segment_length=1, max_episodes=100)
    for i in range(40):  # 40 one-step segments whose first state entry is their index
        episode = _episode(f"e{i}", 1, seed=i)
        episode.boundary_obs[0, 0] = i
        buffer.add_episode(episode)
    rng = np.random.default_rng(0)
    table = np.full((3, 40), 0.5)
    table[:, [3, 17, 29]] = [[0.95, 0.9, 0.8], [0.05, 0.1, 0.2], [0.5, 0.5, 0.5]]  # strong disagreement on 3 pairs
    table[:, 8] = [0.99, 0.99, 0.99]  # confident agreement: not informative
    pairs = [(buffer.episodes[i].segment(0, 1), buffer.episodes[(i + 1) % 40].segment(0, 1)) for i in range(40)]
    picked = top_pairs(pairs, score_pairs(pairs, StubEnsemble(table), "disagreement"), 3)
    assert [int(q.seg0.obs[0, 0]) for q in picked] == [3, 17, 29]
    assert picked[0].score > picked[1].score > picked[2].score
    # Entropy sampling prefers the uncertain pairs instead (p = 0.5 for every member) over the confident one.
    entropy_picked = top_pairs(pairs, score_pairs(pairs, StubEnsemble(table), "entropy"), 36)
    assert 8 not in [int(q.seg0.obs[0, 0]) for q in entropy_picked]
    # Through the buffer: the selected batch is the top of a pool of 10 x batch.
    queries = select_queries(buffer, StubEnsemble(table), 2, "disagreement", rng, pool_factor=10)
    assert len(queries) == 2 and all(q.score >= 0 for q in queries)


def test_selection_with_a_real_ensemble_returns_the_highest_scores_of_the_pool():
    buffer = SegmentBuffer(segment_length=5)
    for i in range(6):
        buffer.add_episode(_episode(f"e{i}", 10, seed=i))
    model = RewardEnsemble(4, 2, hidden=16, seed=0)
    for scheme in ("disagreement", "entropy"):
        queries = select_queries(buffer, model, 4, scheme, np.random.default_rng(1), pool_factor=10)
        assert len(queries) == 4
        rescored = score_pairs([(q.seg0, q.seg1) for q in queries], model, scheme)
        np.testing.assert_allclose(rescored, [q.score for q in queries], rtol=1e-5)
        assert list(rescored) == sorted(rescored, reverse=True)
    uniform = select_queries(buffer, model, 20, "uniform", np.random.default_rng(2))
    assert len(uniform) == 20 and all(q.seg0.key != q.seg1.key for q in uniform)
    with pytest.raises(ValueError, match=r"valid schemes are \['uniform', 'disagreement', 'entropy'\]"):
        select_queries(buffer, model, 4, "random")


def test_the_buffer_keeps_recent_complete_episodes_and_draws_uniform_starts():
    buffer = SegmentBuffer(segment_length=5, max_episodes=3)
    assert not buffer.add_episode(_episode("short", 4))
    assert buffer.too_short == 1
    for i in range(5):
        buffer.add_episode(_episode(f"e{i}", 10, seed=i))
    assert [e.id for e in buffer.episodes] == ["e2", "e3", "e4"] and buffer.n_segments == 18
    starts = [s.start for s in buffer.sample(3000, np.random.default_rng(0))]
    counts = np.bincount(starts, minlength=6)
    assert counts.min() > 400 and max(starts) == 5  # uniform over 0..5
    segment = buffer.episodes[0].segment(5, 5)
    episode = buffer.episodes[0]
    np.testing.assert_array_equal(segment.obs, episode.boundary_obs[5:10])
    np.testing.assert_array_equal(segment.last_obs, episode.boundary_obs[10])  # the episode's final state
    assert segment.true_return == 1.0 and segment.last_stage == 1 and segment.key == "e2@5"
    with pytest.raises(ValueError, match="does not fit"):
        episode.segment(6, 5)
    with pytest.raises(ValueError, match="no complete episode"):
        SegmentBuffer().sample(1, np.random.default_rng(0))


def test_pairs_asked_before_are_not_asked_again():
    from sb3_skip.preferences.query import pair_identity

    buffer = SegmentBuffer(segment_length=5)
    buffer.add_episode(_episode("e0", 7))  # 3 segments: 3 possible questions
    model = RewardEnsemble(4, 2, hidden=8)
    rng = np.random.default_rng(0)
    asked = set()
    for scheme in ("uniform", "disagreement", "uniform"):
        for query in select_queries(buffer, model, 2, scheme, rng, exclude=asked):
            identity = pair_identity(query.seg0, query.seg1)
            assert identity not in asked and query.seg0.key != query.seg1.key
            asked.add(identity)
    assert len(asked) == 3
    assert select_queries(buffer, model, 2, "entropy", rng, exclude=asked) == []
