"""The simulated teacher of skill extraction: it labels trajectories from their recorded source."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sb3_skip.data.dataset import OfflineDataset, OfflineEpisode
from sb3_skip.feedback.labels import TrajectoryLabelStore
from sb3_skip.feedback.teacher import Teacher


class SourceTeacher(Teacher[OfflineEpisode, str]):
    """Labels a trajectory ``structured`` if it is an expert demonstration, else ``noisy``.

    It stands in for a person who watches each trajectory (as the paper's simulated human does).
    """

    name = "simulated-source"

    def label(self, source: str) -> str:
        """The label of a trajectory of the given source."""
        return "structured" if source == "expert" else "noisy"

    def answer_batch(self, queries: Sequence[OfflineEpisode]) -> list[str]:
        """The label of each trajectory (:meth:`label` of its recorded source)."""
        return [self.label(episode.source) for episode in queries]

    def label_fraction(self, dataset: OfflineDataset, store: TrajectoryLabelStore, fraction: float, seed: int) -> list[str]:
        """Label a random ``fraction`` of the dataset's trajectories into ``store``.

        Already labelled trajectories count toward the fraction and are kept (a rerun adds none).

        :param dataset: the offline dataset
        :param store: where the labels go
        :param fraction: share of all trajectories to label, e.g. 0.1 (120 of 1,202)
        :param seed: which trajectories are drawn
        :return: ids of the labelled trajectories
        """
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"The label fraction must be in (0, 1], got {fraction}.")
        wanted = int(round(fraction * len(dataset)))
        existing = store.labels()
        ids = [i for i in dataset.episode_ids if i not in existing]
        missing = max(0, wanted - sum(1 for i in dataset.episode_ids if i in existing))
        chosen = [ids[k] for k in np.random.default_rng(seed).permutation(len(ids))[:missing]]
        store.add_many(zip(chosen, self.answer_batch([dataset.get(i) for i in chosen])), annotator=self.name)
        return [i for i in dataset.episode_ids if i in existing or i in set(chosen)]
