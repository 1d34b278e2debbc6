"""The noisy offline dataset as a local Minari dataset: write collected episodes, load them back.

On-disk layout (Minari 0.5.4, HDF5 backend). ``write_dataset(records, "data/kitchen-noisy-v0")``
produces a folder whose name is the Minari dataset id::

    data/kitchen-noisy-v0/            # dataset id "kitchen-noisy-v0"
        data/metadata.json            # Minari metadata + the sb3_skip keys below
        data/main_data.hdf5           # one group per episode

Every episode stores the flat 59-dim ``observations`` (T + 1), ``actions`` (T), ``rewards`` (T,
subtasks newly completed, any order), ``terminations`` (all False) and ``truncations`` (True at the
last step: collection stops episodes, the kitchen never terminates them), plus these ``infos``,
each with T + 1 rows like Minari's own per-step infos:

- ``qpos`` (T + 1, 30), ``qvel`` (T + 1, 29): noise-free simulator states, to restore or render;
- ``source`` (T + 1,) int8: index into ``metadata["sb3_skip_sources"]`` (``expert``, ``random``);
- ``subtasks_attempted``, ``subtasks_completed`` (T + 1, 7) int8: ordered indices into
  ``metadata["sb3_skip_subtasks"]``, padded with -1;
- ``seed`` (T + 1,) int64: the seed that generated the episode.

The per-episode facts are repeated on every row because Minari has no per-episode array field
that ``minari.load_dataset`` returns (its episode attributes are only reachable through the
storage); a few bytes per step is cheap next to the states. ``metadata.json`` also holds
``sb3_skip_format``, ``sb3_skip_version`` and the counts by source, plus ``extra_metadata``.

To read it with Minari alone: ``MINARI_DATASETS_PATH=data`` then ``minari.load_dataset("kitchen-noisy-v0")``
(or ``minari.MinariDataset("data/kitchen-noisy-v0/data")``).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import minari
import numpy as np
from gymnasium import spaces
from minari.data_collector import EpisodeBuffer
from minari.storage.datasets_root_dir import get_dataset_path

from sb3_skip.envs.episode import SOURCES, EpisodeRecord
from sb3_skip.envs.kitchen import (
    ACTION_DIM,
    COMPLETION_THRESHOLD,
    NQ,
    NV,
    OBS_DIM,
    SUBTASK_GOALS,
    SUBTASK_QPOS_INDICES,
    SUBTASKS,
)

#: Bumped when the layout above changes; the loader refuses newer formats.
FORMAT_VERSION = 1
DEFAULT_DESCRIPTION = (
    "FrankaKitchen-v1 episodes for SkiP: scripted expert demonstrations (noisy) and uniform random "
    "actions, with noise-free simulator states. Written by sb3_skip."
)
#: Where the flat kitchen state sits inside a D4RL-layout Dict observation.
FOREIGN_OBSERVATION_KEY = "observation"
#: ``seed`` of episodes whose seed is unknown (foreign datasets without one).
UNKNOWN_SEED = -1

_OBSERVATION_SPACE = spaces.Box(-np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float64)
_ACTION_SPACE = spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float64)
# Minari's dataset id grammar without a namespace: the folder name is the id.
_DATASET_ID_RE = re.compile(r"[-_\w]+-v\d+")
_METADATA_FILE = "metadata.json"
# Keys write_dataset or Minari own; extra_metadata may not replace them.
_RESERVED_KEYS = {
    "sb3_skip_format",
    "sb3_skip_version",
    "sb3_skip_subtasks",
    "sb3_skip_sources",
    "num_episodes_by_source",
    "dataset_id",
    "observation_space",
    "action_space",
    "env_spec",
    "eval_env_spec",
    "data_format",
    "jpeg_encoding",
    "minari_version",
    "total_episodes",
    "total_steps",
    "dataset_size",
    "description",
    "algorithm_name",
    "author",
    "author_email",
    "code_permalink",
    "combined_datasets",
}


@dataclass
class OfflineEpisode(EpisodeRecord):
    """An episode loaded from a dataset: an :class:`EpisodeRecord` that knows where it came from.

    :param episode_id: ``"<dataset id>:<episode index>"``, unique across the datasets loaded together
    :param state_from_observations: True when ``qpos``/``qvel`` were rebuilt from the (noisy)
        observations of a foreign dataset instead of being recorded from the simulator
    """

    episode_id: str = ""
    state_from_observations: bool = False


class OfflineDataset:
    """Episodes loaded by :func:`load_offline_dataset`, in dataset order.

    :param episodes: the episodes (ids must be unique)
    :param metadata: Minari metadata of each dataset read, keyed by dataset id
    """

    def __init__(self, episodes: Sequence[OfflineEpisode], metadata: dict[str, dict[str, Any]] | None = None):
        self.episodes = list(episodes)
        self.metadata = metadata or {}
        self._index = {episode.episode_id: i for i, episode in enumerate(self.episodes)}
        if len(self._index) != len(self.episodes):
            raise ValueError("Episode ids must be unique; was the same dataset loaded twice?")

    @property
    def episode_ids(self) -> list[str]:
        """Ids of the episodes, in order."""
        return [episode.episode_id for episode in self.episodes]

    @property
    def num_steps(self) -> int:
        """Total number of actions over all episodes."""
        return sum(len(episode) for episode in self.episodes)

    def __len__(self) -> int:
        return len(self.episodes)

    def __iter__(self) -> Iterator[OfflineEpisode]:
        return iter(self.episodes)

    def __getitem__(self, index: int) -> OfflineEpisode:
        return self.episodes[index]

    def get(self, episode_id: str) -> OfflineEpisode:
        """The episode with a given id.

        :param episode_id: an id of :attr:`episode_ids`
        """
        return self.episodes[self._index[episode_id]]

    def counts_by_source(self) -> dict[str, int]:
        """Number of episodes per source, every source listed (``{"expert": 601, "random": 601}``)."""
        counts = dict.fromkeys(SOURCES, 0)
        for episode in self.episodes:
            counts[episode.source] += 1
        return counts

    def select(self, source: str) -> list[OfflineEpisode]:
        """The episodes of one source.

        :param source: ``"expert"`` or ``"random"``
        """
        _check_source(source)
        return [episode for episode in self.episodes if episode.source == source]

    def transitions(self, source: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """All observations and the actions taken in them, concatenated over episodes.

        Final observations (which have no action) are left out, so row i of both arrays belongs
        together. This copies the data: prefer iterating :attr:`episodes` for windows inside episodes.

        :param source: only episodes of this source; all when None
        :return: observations (N, 59) and actions (N, 9)
        """
        episodes = self.episodes if source is None else self.select(source)
        if not episodes:
            return np.zeros((0, OBS_DIM)), np.zeros((0, ACTION_DIM))
        observations = np.concatenate([episode.observations[:-1] for episode in episodes])
        actions = np.concatenate([episode.actions for episode in episodes])
        return observations, actions


def _check_source(source: str) -> None:
    if source not in SOURCES:
        raise ValueError(f"Unknown episode source {source!r}; valid sources are {list(SOURCES)}.")


# --------------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------------


def dataset_id_from_path(out: str | os.PathLike) -> str:
    """The Minari dataset id of an output folder: its name, which must look like ``name-v0``.

    :param out: output folder
    :raises ValueError: when the name is not a valid Minari dataset id
    """
    name = Path(out).name
    if not _DATASET_ID_RE.fullmatch(name):
        stem = re.sub(r"-v\d+$", "", name)
        stem = re.sub(r"[^-_\w]+", "-", stem).strip("-") or "kitchen-noisy"
        raise ValueError(
            f"The output folder name {name!r} is not a Minari dataset id: the folder name becomes the id "
            f"and must look like 'name-v0' (letters, digits, '-' or '_', then -v<version>), "
            f"e.g. {str(Path(out).with_name(f'{stem}-v0'))!r}."
        )
    return name


def _subtask_codes(names: Sequence[str], rows: int, what: str) -> np.ndarray:
    """Ordered subtask names as indices into SUBTASKS padded with -1, repeated on ``rows`` rows."""
    unknown = [name for name in names if name not in SUBTASKS]
    if unknown or len(set(names)) != len(names):
        raise ValueError(f"{what} must be distinct subtasks from {list(SUBTASKS)}, got {list(names)}.")
    row = np.full(len(SUBTASKS), -1, dtype=np.int8)
    row[: len(names)] = [SUBTASKS.index(name) for name in names]
    return np.tile(row, (rows, 1))


def _check_record(record: EpisodeRecord, index: int) -> None:
    steps = len(record)
    expected = {
        "observations": (steps + 1, OBS_DIM),
        "actions": (steps, ACTION_DIM),
        "rewards": (steps,),
        "qpos": (steps + 1, NQ),
        "qvel": (steps + 1, NV),
    }
    if steps == 0:
        raise ValueError(f"Episode {index} has no actions; every episode needs at least one step.")
    for name, shape in expected.items():
        actual = np.shape(getattr(record, name))
        if actual != shape:
            raise ValueError(f"Episode {index}: {name} has shape {actual}, expected {shape}.")


def _episode_buffer(record: EpisodeRecord, index: int) -> EpisodeBuffer:
    """Minari buffer of one record, with the per-episode facts as per-step infos (see module doc)."""
    _check_record(record, index)
    steps = len(record)
    truncations = np.zeros(steps, dtype=bool)
    truncations[-1] = True
    infos = {
        "qpos": np.asarray(record.qpos, dtype=np.float64),
        "qvel": np.asarray(record.qvel, dtype=np.float64),
        "source": np.full(steps + 1, SOURCES.index(record.source), dtype=np.int8),
        "subtasks_attempted": _subtask_codes(record.subtasks_attempted, steps + 1, f"Episode {index}: subtasks_attempted"),
        "subtasks_completed": _subtask_codes(record.subtasks_completed, steps + 1, f"Episode {index}: subtasks_completed"),
        "seed": np.full(steps + 1, record.seed, dtype=np.int64),
    }
    return EpisodeBuffer(
        seed=int(record.seed),
        observations=np.asarray(record.observations, dtype=np.float64),
        actions=np.asarray(record.actions, dtype=np.float64),
        rewards=np.asarray(record.rewards, dtype=np.float64),
        terminations=np.zeros(steps, dtype=bool),
        truncations=truncations,
        infos=infos,
    )


def _dataset_metadata(records: Sequence[EpisodeRecord], extra_metadata: dict[str, Any] | None) -> dict[str, Any]:
    from sb3_skip import __version__

    extra = dict(extra_metadata or {})
    clashes = sorted(_RESERVED_KEYS.intersection(extra))
    if clashes:
        raise ValueError(f"extra_metadata may not set {clashes}: write_dataset records those itself.")
    try:
        json.dumps(extra)
    except TypeError as error:
        raise ValueError(f"extra_metadata must be JSON-serialisable (Minari stores it in metadata.json): {error}") from error
    counts = dict.fromkeys(SOURCES, 0)
    for record in records:
        counts[record.source] += 1
    return {
        "sb3_skip_format": FORMAT_VERSION,
        "sb3_skip_version": __version__,
        "sb3_skip_subtasks": list(SUBTASKS),
        "sb3_skip_sources": list(SOURCES),
        "num_episodes_by_source": counts,
        **extra,
    }


@contextlib.contextmanager
def _minari_datasets_path(root: Path) -> Iterator[None]:
    """Point Minari's dataset root at ``root`` for the duration (Minari reads it at call time)."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if previous is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def _create_minari_dataset(dataset_id: str, buffers: list[EpisodeBuffer], description: str, metadata: dict) -> None:
    """Write the dataset under the current Minari root."""
    with warnings.catch_warnings():
        # Fields Minari recommends but that have no truthful value here (no permalink, no contact).
        warnings.filterwarnings("ignore", message=r".*is set to None", category=UserWarning)
        warnings.filterwarnings("ignore", message=r"env_spec is None", category=UserWarning)
        dataset = minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            observation_space=_OBSERVATION_SPACE,
            action_space=_ACTION_SPACE,
            algorithm_name="sb3_skip scripted experts and uniform random actions",
            description=description,
            data_format="hdf5",
        )
    dataset.storage.update_metadata(metadata)


def _move_into_place(finished: Path, out: Path, trash: Path, overwrite: bool) -> None:
    """Rename the finished dataset folder to ``out`` (an old ``out`` first goes to ``trash``)."""
    replacing = out.exists() or out.is_symlink()
    if replacing:
        if not overwrite:
            raise FileExistsError(f"{out} already exists (created while writing); pass --overwrite to replace it.")
        os.replace(out, trash)
    try:
        os.replace(finished, out)
    except BaseException:
        if replacing:  # put the old dataset back rather than lose it with the staging folder
            os.replace(trash, out)
        raise


def write_dataset(
    records: Sequence[EpisodeRecord],
    out: str | os.PathLike,
    *,
    overwrite: bool = False,
    description: str = DEFAULT_DESCRIPTION,
    extra_metadata: dict[str, Any] | None = None,
) -> Path:
    """Write episodes as a local Minari dataset in the folder ``out`` (layout: see the module doc).

    The dataset is written into a hidden temporary folder next to ``out`` (``.<name>.*.partial``,
    removed afterwards) and renamed into place once complete, so an interrupted write never leaves
    a partial dataset at ``out``; only a hard kill can leave the hidden folder behind. This sets
    ``MINARI_DATASETS_PATH`` for the duration of the write (not thread-safe).

    :param records: the episodes, in the order they will be stored
    :param out: output folder; its name is the Minari dataset id and must look like ``name-v0``
    :param overwrite: replace an existing ``out``
    :param description: Minari's dataset description
    :param extra_metadata: JSON-serialisable entries added to ``metadata.json`` (seed, settings, ...)
    :return: ``out`` as a Path
    :raises ValueError: on a bad folder name, an empty or malformed record list or bad metadata
    :raises FileExistsError: when ``out`` exists and ``overwrite`` is False
    """
    out = Path(out)
    dataset_id = dataset_id_from_path(out)
    if not records:
        raise ValueError("write_dataset needs at least one episode.")
    # Check everything before touching the disk.
    metadata = _dataset_metadata(records, extra_metadata)
    buffers = [_episode_buffer(record, i) for i, record in enumerate(records)]
    if (out.exists() or out.is_symlink()) and not overwrite:
        raise FileExistsError(f"{out} already exists; pass --overwrite (overwrite=True) to replace it.")

    out.parent.mkdir(parents=True, exist_ok=True)
    # Hidden and on the same filesystem as out, so the final rename is atomic; absolute because
    # Minari 0.5.4 mis-joins relative data paths when it measures the dataset size.
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent.resolve()))
    try:
        with _minari_datasets_path(staging):
            _create_minari_dataset(dataset_id, buffers, description, metadata)
        _move_into_place(staging / dataset_id, out, staging / "replaced", overwrite)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return out


# --------------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------------


def _find_data_folder(path: Path) -> Path | None:
    """The Minari ``data`` folder of a dataset folder (``<id>/`` or ``<id>/data/``), if any."""
    for candidate in (path / "data", path):
        if (candidate / _METADATA_FILE).is_file():
            return candidate
    return None


def resolve_dataset_path(path_or_id: str | os.PathLike) -> Path:
    """Find the Minari ``data`` folder of a dataset given by folder or by Minari id.

    :param path_or_id: a dataset folder, or an id under ``MINARI_DATASETS_PATH`` (``~/.minari/datasets``)
    :raises FileNotFoundError: when neither exists
    :raises ValueError: when the folder exists but holds no Minari dataset
    """
    path = Path(path_or_id)
    if path.exists():
        if not path.is_dir():
            raise ValueError(f"{path} is a file; a Minari dataset is a folder (as written by `sb3-skip collect`).")
        data_folder = _find_data_folder(path)
        if data_folder is None:
            raise ValueError(
                f"{path} is not a Minari dataset: it has no data/{_METADATA_FILE}. "
                "Pass the folder that `sb3-skip collect --out` wrote (or write_dataset), or a Minari dataset id."
            )
        return data_folder
    by_id = get_dataset_path(str(path_or_id)) / "data"
    if (by_id / _METADATA_FILE).is_file():
        return by_id
    raise FileNotFoundError(
        f"No dataset {str(path_or_id)!r}: it is neither an existing folder nor a Minari dataset id under "
        f"{get_dataset_path()} (set MINARI_DATASETS_PATH to look elsewhere). "
        "Create one with `sb3-skip collect --out <folder>`."
    )


def read_metadata(path_or_id: str | os.PathLike) -> dict[str, Any]:
    """The raw ``metadata.json`` of a dataset (counts, sb3_skip keys), without opening its data.

    :param path_or_id: a dataset folder or a Minari dataset id
    """
    with open(resolve_dataset_path(path_or_id) / _METADATA_FILE) as file:
        return json.load(file)


def open_minari_dataset(path_or_id: str | os.PathLike) -> minari.MinariDataset:
    """Open a Minari dataset by folder or id and check that it holds kitchen data.

    :param path_or_id: a dataset folder or a Minari dataset id
    :raises ValueError: when the spaces are not the kitchen's 59-dim observation / 9-dim action
    """
    data_folder = resolve_dataset_path(path_or_id)
    with _damaged_file_is_named(data_folder):
        dataset = minari.MinariDataset(data_folder)
    _kitchen_observation_key(dataset)
    return dataset


@contextlib.contextmanager
def _damaged_file_is_named(data_folder: Path) -> Iterator[None]:
    """Turn h5py's error on a truncated or corrupted data file into one that names it and says what to do."""
    try:
        yield
    except (OSError, KeyError) as error:
        files = sorted(p.name for p in data_folder.glob("*.hdf5")) or ["main_data.hdf5"]
        raise ValueError(
            f"The dataset at {data_folder} cannot be read: {', '.join(files)} is damaged (truncated or corrupted; "
            f"h5py: {error}). Restore it from a copy, or write it again with `sb3-skip collect --out "
            f"{data_folder.parent} --overwrite` (collection is reproducible from its seed)."
        ) from error


def _kitchen_observation_key(dataset: minari.MinariDataset) -> str | None:
    """Key of the flat state in a Dict observation (None for a flat Box); checks the spaces."""
    observation_space, key = dataset.observation_space, None
    if isinstance(observation_space, spaces.Dict) and FOREIGN_OBSERVATION_KEY in observation_space.spaces:
        observation_space, key = observation_space[FOREIGN_OBSERVATION_KEY], FOREIGN_OBSERVATION_KEY
    action_space = dataset.action_space
    if not (
        isinstance(observation_space, spaces.Box)
        and observation_space.shape == (OBS_DIM,)
        and isinstance(action_space, spaces.Box)
        and action_space.shape == (ACTION_DIM,)
    ):
        raise ValueError(
            f"Dataset {dataset.id!r} is not a kitchen dataset: expected the kitchen's {OBS_DIM}-dim observation / "
            f"{ACTION_DIM}-dim action (the observation a Box, or a Dict with a {OBS_DIM}-dim "
            f"{FOREIGN_OBSERVATION_KEY!r}), got observation space {dataset.observation_space} and action space "
            f"{action_space}. "
            "Use a FrankaKitchen-v1 dataset (written by `sb3-skip collect`, or D4RL/kitchen/*-v2)."
        )
    return key


def completed_subtasks(qpos: np.ndarray) -> list[str]:
    """Subtasks that become done during an episode, in the order they first do (any-order rule).

    A subtask already done in the first state does not count; ties go in :data:`SUBTASKS` order.

    :param qpos: joint positions over an episode, shape (T + 1, 30)
    """
    first_steps = {}
    for name in SUBTASKS:
        distance = np.linalg.norm(qpos[:, SUBTASK_QPOS_INDICES[name]] - SUBTASK_GOALS[name], axis=1)
        done = distance < COMPLETION_THRESHOLD
        became_done = np.flatnonzero(done[1:] & ~done[:-1])
        if not done[0] and len(became_done):
            first_steps[name] = became_done[0]
    return sorted(first_steps, key=lambda name: (first_steps[name], SUBTASKS.index(name)))


def _decode_subtasks(codes: np.ndarray, names: Sequence[str]) -> list[str]:
    return [names[i] for i in codes[0] if i >= 0]


def _episode_from_sb3_skip(episode: minari.EpisodeData, episode_id: str, metadata: dict[str, Any]) -> OfflineEpisode:
    infos, names = episode.infos, metadata["sb3_skip_subtasks"]
    return OfflineEpisode(
        observations=episode.observations,
        actions=episode.actions,
        rewards=episode.rewards,
        qpos=infos["qpos"],
        qvel=infos["qvel"],
        source=metadata["sb3_skip_sources"][int(infos["source"][0])],
        subtasks_attempted=_decode_subtasks(infos["subtasks_attempted"], names),
        subtasks_completed=_decode_subtasks(infos["subtasks_completed"], names),
        seed=int(infos["seed"][0]),
        episode_id=episode_id,
    )


def _episode_from_foreign(episode: minari.EpisodeData, episode_id: str, key: str | None, seed: int | None) -> OfflineEpisode:
    """An expert episode of another kitchen dataset (D4RL layout): states rebuilt from observations.

    What was attempted is unknown there, so the subtasks it evidently completed stand for it.
    """
    observations = episode.observations[key] if key is not None else episode.observations
    observations = np.asarray(observations, dtype=np.float64)
    # Observation = [robot qpos 0-8 | robot qvel 9-17 | object qpos 18-38 | object qvel 39-58].
    qpos = np.concatenate([observations[:, :9], observations[:, 18:39]], axis=1)
    qvel = np.concatenate([observations[:, 9:18], observations[:, 39:59]], axis=1)
    completed = completed_subtasks(qpos)
    return OfflineEpisode(
        observations=observations,
        actions=np.asarray(episode.actions, dtype=np.float64),
        rewards=np.asarray(episode.rewards, dtype=np.float64),
        qpos=qpos,
        qvel=qvel,
        source="expert",
        subtasks_attempted=list(completed),
        subtasks_completed=completed,
        seed=UNKNOWN_SEED if seed is None else int(seed),
        episode_id=episode_id,
        state_from_observations=True,
    )


def _read_episodes(dataset: minari.MinariDataset) -> list[OfflineEpisode]:
    metadata = dataset.storage.metadata
    key = _kitchen_observation_key(dataset)
    file_format = metadata.get("sb3_skip_format")
    if file_format is not None and file_format > FORMAT_VERSION:
        raise ValueError(
            f"Dataset {dataset.id!r} has sb3_skip format {file_format}, newer than this sb3_skip reads "
            f"({FORMAT_VERSION}); upgrade sb3_skip."
        )
    episodes = []
    with _damaged_file_is_named(Path(dataset.storage.data_path)):
        seeds = [m.get("seed") for m in dataset.storage.get_episode_metadata(dataset.episode_indices)]
        for episode, seed in zip(dataset.iterate_episodes(), seeds):
            episode_id = f"{dataset.id}:{episode.id}"
            if file_format is not None:
                episodes.append(_episode_from_sb3_skip(episode, episode_id, metadata))
            else:
                episodes.append(_episode_from_foreign(episode, episode_id, key, seed))
    return episodes


def _public_metadata(dataset: minari.MinariDataset) -> dict[str, Any]:
    # Spaces are objects, not metadata one wants to print or compare.
    return {k: v for k, v in dataset.storage.metadata.items() if k not in ("observation_space", "action_space")}


def load_offline_dataset(
    path_or_id: str | os.PathLike,
    *,
    expert_dataset: str | os.PathLike | None = None,
) -> OfflineDataset:
    """Load a dataset written by :func:`write_dataset`, optionally with another dataset's experts.

    A dataset not written by sb3_skip (e.g. a downloaded ``D4RL/kitchen/mixed-v2``: Dict observation
    with a 59-dim ``"observation"``, no simulator states) is read as expert demonstrations: every
    episode gets source ``"expert"``, ``qpos``/``qvel`` are rebuilt approximately from the
    observations (``state_from_observations=True``) and the completed subtasks (also used as the
    attempted ones) are derived from them.

    :param path_or_id: a dataset folder or a Minari dataset id (under ``MINARI_DATASETS_PATH``)
    :param expert_dataset: a further dataset (folder or id) whose episodes are added as the expert part
    :return: the episodes of ``path_or_id`` then those of ``expert_dataset``
    :raises FileNotFoundError: when a dataset cannot be found
    :raises ValueError: when a folder is not a Minari dataset, or not kitchen data
    """
    datasets = [open_minari_dataset(path_or_id)]
    if expert_dataset is not None:
        datasets.append(open_minari_dataset(expert_dataset))
    episodes = [_read_episodes(dataset) for dataset in datasets]
    if expert_dataset is not None:
        non_expert = [episode.episode_id for episode in episodes[1] if episode.source != "expert"]
        if non_expert:
            raise ValueError(
                f"expert_dataset {str(expert_dataset)!r} holds {len(non_expert)} non-expert episodes "
                f"(e.g. {non_expert[0]}); pass it as the main dataset instead."
            )
    return OfflineDataset(
        [episode for part in episodes for episode in part],
        metadata={dataset.id: _public_metadata(dataset) for dataset in datasets},
    )
