"""The offline dataset: Minari round trip, per-episode facts, validation, D4RL-layout experts, atomicity."""

import os

import minari
import numpy as np
import pytest
from gymnasium import spaces
from minari.data_collector import EpisodeBuffer
from minari.dataset._storages.hdf5_storage import HDF5Storage

from sb3_skip.data.dataset import load_offline_dataset, write_dataset
from sb3_skip.envs.episode import EpisodeRecord
from sb3_skip.envs.kitchen import SUBTASK_GOALS

# Synthetic datasets built here with Minari directly: its "no author / permalink" warnings are noise.
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

FACTS = [  # source, attempted, completed, seed
    ("expert", ["microwave", "kettle"], ["microwave", "kettle"], 11),
    ("random", [], ["slide cabinet"], 12),
    ("expert", ["kettle", "bottom burner", "slide cabinet"], ["kettle"], 13),
    ("random", [], [], 14),
]


def _record(rng: np.random.Generator, steps: int, source: str, attempted, completed, seed: int) -> EpisodeRecord:
    return EpisodeRecord(
        observations=rng.normal(size=(steps + 1, 59)),
        actions=rng.uniform(-1, 1, size=(steps, 9)),
        rewards=rng.integers(0, 2, size=steps).astype(float),
        qpos=rng.normal(size=(steps + 1, 30)),
        qvel=rng.normal(size=(steps + 1, 29)),
        source=source,
        subtasks_attempted=list(attempted),
        subtasks_completed=list(completed),
        seed=seed,
    )


@pytest.fixture(autouse=True)
def minari_root(tmp_path_factory, monkeypatch):
    """Keep Minari's dataset root out of the home folder (looking an id up creates it)."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path_factory.mktemp("minari-root")))


@pytest.fixture
def records() -> list[EpisodeRecord]:
    rng = np.random.default_rng(0)
    return [_record(rng, 5 + i, *facts) for i, facts in enumerate(FACTS)]


def _assert_matches(episodes, records) -> None:
    assert len(episodes) == len(records)
    for episode, record in zip(episodes, records):
        assert episode.source == record.source
        assert episode.subtasks_attempted == record.subtasks_attempted
        assert episode.subtasks_completed == record.subtasks_completed
        assert episode.seed == record.seed
        np.testing.assert_array_equal(episode.observations, record.observations)
        np.testing.assert_array_equal(episode.actions, record.actions)
        np.testing.assert_array_equal(episode.qpos, record.qpos)
        np.testing.assert_array_equal(episode.qvel, record.qvel)


def _minari_dataset(monkeypatch, root, dataset_id, observation_space, action_space, buffers) -> None:
    """Create a Minari dataset under ``root`` (it becomes MINARI_DATASETS_PATH)."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    minari.create_dataset_from_buffers(dataset_id, buffers, observation_space=observation_space, action_space=action_space)


def _buffer(observations, steps: int, rng: np.random.Generator) -> EpisodeBuffer:
    return EpisodeBuffer(
        observations=observations,
        actions=rng.uniform(-1, 1, size=(steps, 9)),
        rewards=np.zeros(steps),
        terminations=np.zeros(steps, dtype=bool),
        truncations=np.r_[np.zeros(steps - 1, dtype=bool), True],
    )


def test_round_trip_through_load_offline_dataset(tmp_path, records):
    out = write_dataset(records, tmp_path / "tiny-v0", extra_metadata={"seed": 0})
    assert out == tmp_path / "tiny-v0"

    dataset = load_offline_dataset(out)
    _assert_matches(dataset.episodes, records)
    assert len(dataset) == 4
    assert dataset.counts_by_source() == {"expert": 2, "random": 2}
    assert dataset.episode_ids == ["tiny-v0:0", "tiny-v0:1", "tiny-v0:2", "tiny-v0:3"]
    assert dataset.get("tiny-v0:2").subtasks_attempted == ["kettle", "bottom burner", "slide cabinet"]
    assert [e.seed for e in dataset.select("random")] == [12, 14]

    metadata = dataset.metadata["tiny-v0"]
    assert metadata["num_episodes_by_source"] == {"expert": 2, "random": 2}
    assert metadata["seed"] == 0 and metadata["sb3_skip_format"] == 1
    assert metadata["sb3_skip_version"] == "0.1.0"

    observations, actions = dataset.transitions("expert")
    assert observations.shape == (5 + 7, 59) and actions.shape == (5 + 7, 9)
    np.testing.assert_array_equal(observations[:5], records[0].observations[:-1])


def test_round_trip_through_minari_load_dataset(tmp_path, records, monkeypatch):
    write_dataset(records, tmp_path / "tiny-v0")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))

    dataset = minari.load_dataset("tiny-v0")
    assert dataset.total_episodes == 4
    assert dataset.total_steps == sum(len(record) for record in records)
    episode = dataset[2]
    np.testing.assert_array_equal(episode.infos["qpos"], records[2].qpos)
    assert episode.infos["qvel"].shape == (len(records[2]) + 1, 29)
    sources = dataset.storage.metadata["sb3_skip_sources"]
    assert [sources[int(e.infos["source"][0])] for e in dataset] == [f[0] for f in FACTS]
    assert episode.truncations[-1] and not episode.terminations.any()

    # The id also works with sb3_skip's loader.
    _assert_matches(load_offline_dataset("tiny-v0").episodes, records)


def test_existing_output_needs_overwrite(tmp_path, records):
    out = tmp_path / "tiny-v0"
    write_dataset(records, out)
    with pytest.raises(FileExistsError, match="--overwrite"):
        write_dataset(records[:1], out)
    assert len(load_offline_dataset(out)) == 4  # untouched

    write_dataset(records[:1], out, overwrite=True)
    _assert_matches(load_offline_dataset(out).episodes, records[:1])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny-v0"]  # the replaced copy is gone


def test_output_name_must_be_a_dataset_id(tmp_path, records):
    with pytest.raises(ValueError, match="name-v0") as error:
        write_dataset(records, tmp_path / "my dataset")
    assert "my-dataset-v0" in str(error.value)
    assert not any(tmp_path.iterdir())


def test_malformed_record_is_rejected_before_writing(tmp_path, records):
    records[1].qpos = records[1].qpos[:, :9]
    with pytest.raises(ValueError, match=r"Episode 1: qpos has shape \(7, 9\), expected \(7, 30\)"):
        write_dataset(records, tmp_path / "tiny-v0")
    assert not any(tmp_path.iterdir())


def test_crash_while_writing_leaves_nothing_at_out(tmp_path, records, monkeypatch):
    out = tmp_path / "tiny-v0"
    real_update = HDF5Storage.update_episodes

    def crash_after_first_episode(storage, episodes):
        real_update(storage, list(episodes)[:1])
        raise RuntimeError("simulated crash")

    monkeypatch.setattr(HDF5Storage, "update_episodes", crash_after_first_episode)
    with pytest.raises(RuntimeError, match="simulated crash"):
        write_dataset(records, out)
    assert not out.exists()
    assert not any(tmp_path.iterdir()), "a temporary folder was left behind"
    with pytest.raises(FileNotFoundError):
        load_offline_dataset(out)


def test_crash_while_overwriting_keeps_the_old_dataset(tmp_path, records, monkeypatch):
    out = write_dataset(records, tmp_path / "tiny-v0")

    def crash(storage, episodes):
        raise RuntimeError("simulated crash")

    monkeypatch.setattr(HDF5Storage, "update_episodes", crash)
    with pytest.raises(RuntimeError):
        write_dataset(records[:1], out, overwrite=True)
    monkeypatch.undo()
    _assert_matches(load_offline_dataset(out).episodes, records)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny-v0"]


def test_missing_path_and_non_minari_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari-root"))
    with pytest.raises(FileNotFoundError, match="sb3-skip collect"):
        load_offline_dataset(tmp_path / "absent-v0")
    plain = tmp_path / "plain-v0"
    (plain / "data").mkdir(parents=True)
    (plain / "notes.txt").write_text("not a dataset")
    with pytest.raises(ValueError, match="is not a Minari dataset"):
        load_offline_dataset(plain)


def test_wrong_observation_shape_is_rejected(tmp_path, monkeypatch):
    rng = np.random.default_rng(1)
    _minari_dataset(
        monkeypatch,
        tmp_path,
        "small-obs-v0",
        spaces.Box(-np.inf, np.inf, shape=(10,)),
        spaces.Box(-1, 1, shape=(9,)),
        [_buffer(rng.normal(size=(4, 10)), 3, rng)],
    )
    with pytest.raises(ValueError, match="expected the kitchen's 59-dim observation / 9-dim action") as error:
        load_offline_dataset("small-obs-v0")
    assert "(10,)" in str(error.value)


def _d4rl_layout_episode(steps: int, rng: np.random.Generator) -> dict:
    """Observations of D4RL/kitchen/*-v2: microwave opens at step 2, then the kettle reaches its goal at step 4."""
    flat = rng.normal(scale=0.01, size=(steps + 1, 59))
    flat[2:, 31] = -0.75  # microwave: object qpos 22 is observation 31
    flat[4:, 32:39] = SUBTASK_GOALS["kettle"]  # kettle: qpos 23-29 are observations 32-38
    goals = {"microwave": flat[:, 31:32], "kettle": flat[:, 32:39]}
    return {"observation": flat, "achieved_goal": goals, "desired_goal": goals}


def test_d4rl_layout_dataset_loads_as_experts(tmp_path, records, monkeypatch):
    rng = np.random.default_rng(2)
    goal_space = spaces.Dict({"microwave": spaces.Box(-np.inf, np.inf, (1,)), "kettle": spaces.Box(-np.inf, np.inf, (7,))})
    observation_space = spaces.Dict(
        {"observation": spaces.Box(-np.inf, np.inf, (59,)), "achieved_goal": goal_space, "desired_goal": goal_space}
    )
    observations = [_d4rl_layout_episode(steps, rng) for steps in (6, 8)]
    _minari_dataset(
        monkeypatch,
        tmp_path / "minari-root",
        "D4RL/kitchen/fake-v2",
        observation_space,
        spaces.Box(-1, 1, (9,)),
        [_buffer(obs, len(obs["observation"]) - 1, rng) for obs in observations],
    )
    write_dataset(records, tmp_path / "tiny-v0")

    dataset = load_offline_dataset(tmp_path / "tiny-v0", expert_dataset="D4RL/kitchen/fake-v2")
    assert len(dataset) == 6
    assert dataset.counts_by_source() == {"expert": 4, "random": 2}
    assert dataset.episode_ids[-2:] == ["D4RL/kitchen/fake-v2:0", "D4RL/kitchen/fake-v2:1"]
    for expert, obs in zip(dataset.episodes[-2:], observations):
        flat = obs["observation"]
        assert expert.source == "expert" and expert.state_from_observations
        assert expert.subtasks_completed == ["microwave", "kettle"]
        assert expert.subtasks_attempted == ["microwave", "kettle"]
        np.testing.assert_array_equal(expert.observations, flat)
        np.testing.assert_array_equal(expert.qpos[:, :9], flat[:, :9])
        np.testing.assert_array_equal(expert.qpos[:, 9:], flat[:, 18:39])
        np.testing.assert_array_equal(expert.qvel, np.concatenate([flat[:, 9:18], flat[:, 39:59]], axis=1))

    # On its own it is all experts, too.
    assert load_offline_dataset("D4RL/kitchen/fake-v2").counts_by_source() == {"expert": 2, "random": 0}


def test_expert_dataset_with_random_episodes_is_rejected(tmp_path, records):
    write_dataset(records[:1], tmp_path / "main-v0")
    write_dataset(records, tmp_path / "mixed-v0")
    with pytest.raises(ValueError, match="non-expert episodes"):
        load_offline_dataset(tmp_path / "main-v0", expert_dataset=tmp_path / "mixed-v0")


def test_failed_final_rename_restores_the_old_dataset(tmp_path, records, monkeypatch):
    out = write_dataset(records, tmp_path / "tiny-v0")
    real_replace = os.replace

    def fail_on_new_dataset(src, dst):
        if str(src).endswith(".partial/tiny-v0"):
            raise OSError("simulated failure of the final rename")
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", fail_on_new_dataset)
    with pytest.raises(OSError, match="final rename"):
        write_dataset(records[:1], out, overwrite=True)
    monkeypatch.undo()
    _assert_matches(load_offline_dataset(out).episodes, records)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny-v0"]


def test_extra_metadata_may_not_replace_recorded_keys(tmp_path, records):
    with pytest.raises(ValueError, match="total_episodes"):
        write_dataset(records, tmp_path / "tiny-v0", extra_metadata={"total_episodes": 1})
    with pytest.raises(ValueError, match="JSON"):
        write_dataset(records, tmp_path / "tiny-v0", extra_metadata={"when": object()})
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("damage", ["truncated", "overwritten"])
def test_a_damaged_data_file_is_named_with_what_to_do(tmp_path, records, damage):
    out = write_dataset(records, tmp_path / "tiny-v0")
    data_file = out / "data" / "main_data.hdf5"
    size = data_file.stat().st_size
    if damage == "truncated":  # a copy cut short
        os.truncate(data_file, size // 2)
    else:  # the episodes' bytes replaced, the header kept
        with open(data_file, "r+b") as f:
            f.seek(4096)
            f.write(np.random.default_rng(0).bytes(size - 4096))
    with pytest.raises(ValueError, match=r"main_data\.hdf5 is damaged .*sb3-skip collect --out"):
        load_offline_dataset(out)
