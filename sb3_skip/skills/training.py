"""What skill extraction and the prior refit share: the dataset check, the learning-rate schedule, the
floor of a trajectory's sampling weight and the reading of a resumable state."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from sb3_skip.common.atomic import torch_load
from sb3_skip.data.dataset import OfflineDataset
from sb3_skip.envs.kitchen import ACTION_DIM, OBS_DIM

#: Smallest sampling weight of a trajectory (of a largest of 1 for ``skip`` weighting): it keeps every
#: trajectory reachable and bounds the importance ratio w / weight.
MIN_TRAJECTORY_WEIGHT = 1e-3


def check_dataset(dataset: OfflineDataset) -> None:
    """Refuse a dataset whose observations or actions are not the kitchen's, with what was found."""
    for episode in dataset:
        if episode.observations.shape[1] != OBS_DIM or episode.actions.shape[1] != ACTION_DIM:
            raise ValueError(
                f"Episode {episode.episode_id} has {episode.observations.shape[1]}-dim observations and "
                f"{episode.actions.shape[1]}-dim actions; skill extraction expects the kitchen's {OBS_DIM} and {ACTION_DIM}."
            )


def cosine_learning_rate(lr: float, step: int, steps: int) -> float:
    """``lr`` decayed along half a cosine to 0 at gradient step ``steps`` (``step`` 0-based)."""
    return 0.5 * lr * (1.0 + math.cos(math.pi * min(step, steps) / steps))


def read_state(path: Path, run_dir: Path, what: str) -> dict[str, Any] | None:
    """A saved training state, ``None`` if there is none; a damaged or foreign file is refused with what to do.

    :param path: the state file
    :param run_dir: the run's folder, named in the error as the thing to delete
    :param what: what kind of run it belongs to, for the error
    """
    if not path.is_file():
        return None
    try:
        return torch_load(path)
    except Exception as error:  # a foreign or damaged file (states themselves are written atomically)
        raise ValueError(f"{path} is not a readable {what} state ({error}); delete {run_dir} to start over.") from error
