"""Asking a person for trajectory labels: the extraction phase's queue in the label store.

``sb3-skip label --store labels.db --request-trajectories DATASET --label-fraction 0.1`` requests
labels for a random share of a dataset's trajectories (the same share and draw as the simulated
teacher's ``sb3-skip extract --label-fraction``); each request carries the episode's simulator
states, so the app renders it without the dataset. ``sb3-skip extract --teacher store --labels
labels.db`` then trains on the labels given so far.
"""

from __future__ import annotations

import numpy as np

from sb3_skip.data.dataset import OfflineDataset
from sb3_skip.feedback.labels import TrajectoryLabelStore


def choose_trajectories(dataset: OfflineDataset, store: TrajectoryLabelStore, fraction: float, seed: int) -> list[str]:
    """Episode ids to label so that ``fraction`` of the dataset is labelled or requested.

    Episodes already labelled or requested count toward the share; the rest are drawn at random
    (as :meth:`~sb3_skip.feedback.trajectory_teacher.SourceTeacher.label_fraction` draws them).
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"The label fraction must be in (0, 1], got {fraction}.")
    wanted = int(round(fraction * len(dataset)))
    covered = set(store.labels()) | {r.episode_id for r in store.open_requests()}
    have = sum(1 for i in dataset.episode_ids if i in covered)
    candidates = [i for i in dataset.episode_ids if i not in covered]
    missing = max(0, wanted - have)
    return [candidates[k] for k in np.random.default_rng(seed).permutation(len(candidates))[:missing]]


def request_trajectories(
    dataset: OfflineDataset, store: TrajectoryLabelStore, fraction: float, seed: int = 0, dataset_name: str = ""
) -> list[int]:
    """Request labels for a random share of a dataset's trajectories (see :func:`choose_trajectories`).

    :param dataset: the offline dataset (episodes with per-step ``qpos`` / ``qvel``)
    :param store: the label store the app and ``sb3-skip extract --teacher store`` share
    :param fraction: share of all trajectories to have labelled or requested
    :param seed: which trajectories are drawn
    :param dataset_name: recorded with each request (e.g. the dataset's path)
    :return: ids of the new requests
    """
    chosen = choose_trajectories(dataset, store, fraction, seed)
    return store.request_many(((i, dataset.get(i).qpos, dataset.get(i).qvel) for i in chosen), dataset=dataset_name)
