"""Collection: parallel workers, random episodes from expert states, the written dataset reloads."""

import minari
import numpy as np
import pytest

from sb3_skip.data import collect
from sb3_skip.data.collect import collect_episodes, random_episode
from sb3_skip.data.dataset import load_offline_dataset
from sb3_skip.envs.kitchen import subtasks_done

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


@pytest.fixture(autouse=True)
def short_random_episodes(monkeypatch):
    monkeypatch.setattr(collect, "RANDOM_EPISODE_STEPS", 30)
    # Only 3-subtask demos keep the test short.
    original = collect.expert_episode
    monkeypatch.setattr(collect, "expert_episode", lambda seed, index, **kw: original(seed, index, lengths=(3,), **kw))


def test_random_episode_starts_from_the_given_state():
    start = np.zeros(30)
    start[:9] = [0.1, -1.6, 1.8, -2.4, 0.3, 0.7, 1.6, 0.04, 0.04]
    start[22] = -0.7  # microwave open
    start[23:30] = [-0.269, 0.35, 1.62, 1.0, 0.0, 0.0, 0.0]
    record = random_episode(seed=0, index=0, start_qpos=start, steps=25)
    np.testing.assert_allclose(record.qpos[0], start)
    np.testing.assert_allclose(record.qvel[0], 0.0)
    assert record.source == "random" and len(record) == 25
    assert "microwave" in subtasks_done(record.qpos[0])
    assert np.abs(record.actions).max() <= 1.0 and record.actions.std() > 0.4


@pytest.mark.slow
def test_collection_is_independent_of_the_worker_count():
    one = collect_episodes(n_expert=2, n_random=2, workers=1, seed=7, progress=False)
    two = collect_episodes(n_expert=2, n_random=2, workers=2, seed=7, progress=False)
    assert [r.source for r in two] == ["expert", "expert", "random", "random"]
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a.actions, b.actions)
        assert a.subtasks_completed == b.subtasks_completed
    for record in two[:2]:
        assert record.subtasks_completed == record.subtasks_attempted and len(record.subtasks_attempted) == 3
    # Random episodes start at a state of some expert demonstration.
    expert_states = np.concatenate([r.qpos for r in two[:2]])
    for record in two[2:]:
        assert np.min(np.abs(expert_states - record.qpos[0]).max(axis=1)) < 1e-12


@pytest.mark.slow
def test_cli_collect_writes_a_dataset_that_minari_and_the_loader_read(tmp_path, monkeypatch, capsys):
    from sb3_skip.cli.main import main

    out = tmp_path / "tiny-noisy-v0"
    argv = [
        "collect",
        "--expert",
        "2",
        "--random",
        "2",
        "--out",
        str(out),
        "--workers",
        "2",
        "--seed",
        "1",
        "--demo-noise",
        "0.03",
        "--ordering",
        "chained",
        "--pace",
        "brisk",
    ]
    assert main(argv) == 0
    assert "4 episodes" in capsys.readouterr().out
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    dataset = minari.load_dataset("tiny-noisy-v0")
    assert dataset.total_episodes == 4
    assert dataset.storage.metadata["expert_max_action"] == 0.9  # the expert's smoothing is recorded
    assert dataset.storage.metadata["demo_action_noise"] == 0.03  # the fidelity benchmark reads it
    assert dataset.storage.metadata["subtask_ordering"] == "chained"
    assert dataset.storage.metadata["expert_pace"] == "brisk"
    assert dataset.storage.metadata["successor_weights"]["microwave"] == {"kettle": 5.0}
    loaded = load_offline_dataset(out)
    assert loaded.counts_by_source() == {"expert": 2, "random": 2}
    episodes = list(loaded)
    for minari_episode, episode in zip(dataset.iterate_episodes(), episodes):
        np.testing.assert_allclose(minari_episode.actions, episode.actions)
    experts = loaded.select("expert")
    assert all(e.subtasks_completed == e.subtasks_attempted and len(e.subtasks_attempted) == 3 for e in experts)
    # Existing output: refused before any collection starts, with a hint.
    assert main(["collect", "--expert", "1", "--random", "0", "--out", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_bad_collection_arguments():
    with pytest.raises(ValueError, match="at least one expert"):
        collect_episodes(n_expert=0, n_random=3, progress=False)
    with pytest.raises(ValueError, match="action noise must be a standard deviation"):
        collect_episodes(n_expert=1, n_random=0, progress=False, demo_noise=-0.1)
    with pytest.raises(ValueError, match="Unknown subtask ordering 'sorted'; choose one of"):
        collect_episodes(n_expert=1, n_random=0, progress=False, ordering="sorted")
    with pytest.raises(ValueError, match="Unknown expert pace 'fast'"):
        collect_episodes(n_expert=1, n_random=0, progress=False, pace="fast")


def test_the_demonstrations_noise_is_the_one_asked_for():
    from sb3_skip.data.collect import expert_episode

    quiet = expert_episode(7, 0, action_noise=0.0)
    noisy = expert_episode(7, 0, action_noise=0.05)
    # Same seed, same style and subtasks: the first command differs by the noise draw alone.
    assert quiet.subtasks_attempted == noisy.subtasks_attempted
    np.testing.assert_array_equal(quiet.actions, expert_episode(7, 0, action_noise=0.0).actions)
    first = np.abs(noisy.actions[0] - quiet.actions[0])
    assert 0 < first.max() < 0.25 and 0.01 < first.mean() < 0.1
