"""SURF's additions to reward learning: confident pseudo-labels on unlabelled pairs, temporal cropping.

Park, Seo, Shin, Lee, Abbeel, Lee, "SURF: Semi-supervised Reward Learning with Data Augmentation for
Feedback-efficient Preference-based Reinforcement Learning", ICLR 2022 (alinlab/SURF,
``reward_model_semi_dataaug.py``):

- **Pseudo-labels.** Each session also draws ``unlabelled_ratio x query_batch`` pairs that nobody is
  asked about (SURF's ``inv_label_ratio``, 10) into a pool of unlabelled pairs. While the reward model
  trains, every batch of labelled pairs comes with ``batch_ratio`` times as many pooled pairs (SURF's
  ``mu``, 1); a member labels each pooled pair with its own prediction on the whole segments, and
  only where that prediction is at least ``threshold`` confident (SURF's ``threshold_u``) is the pair
  trained on, with that label and weight ``weight`` (SURF's ``lambda_u``, 1).
- **Temporal cropping.** Both segments of a pair (labelled or pooled) are summed over a window of
  the same random length, each at its own random start: a pair's label should not depend on one
  skill at a segment's edge. SURF draws its segments longer than the teacher's (by a margin on each
  side) and crops them to around the teacher's length; here a segment is exactly what the teacher
  judged, so the window lies inside it: up to ``crop`` of its M skill transitions are cut, and the
  window's start moves over what is left (with M = 5 and ``crop`` 2: 3 to 5 skills).

Both are off by default (``threshold`` None, ``crop`` 0): the reward model then trains exactly as
PEBBLE's and SkiP's.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch as th


@dataclass(frozen=True)
class SemiSupervision:
    """SURF's settings of the reward model's training (module docstring).

    :param threshold: least confidence, max(p, 1 - p), of a member's prediction for its pseudo-label
        to be trained on (SURF: 0.95-0.99); None: no pseudo-labels (and no pool is drawn)
    :param weight: weight of the pseudo-labelled loss beside the labelled one
    :param unlabelled_ratio: unlabelled pairs drawn into the pool per query asked
    :param batch_ratio: pooled pairs per labelled pair in a training batch
    :param crop: most skill transitions cut from a segment by temporal cropping (0: no cropping)
    """

    threshold: float | None = None
    weight: float = 1.0
    unlabelled_ratio: int = 10
    batch_ratio: int = 1
    crop: int = 0

    def __post_init__(self):
        if self.threshold is not None and not 0.5 <= self.threshold < 1.0:
            raise ValueError(f"The pseudo-label threshold must be in [0.5, 1) or None, got {self.threshold}.")
        if not self.weight >= 0:
            raise ValueError(f"The pseudo-label weight must be >= 0, got {self.weight}.")
        if int(self.unlabelled_ratio) < 1 or int(self.batch_ratio) < 1:
            raise ValueError(
                f"unlabelled_ratio and batch_ratio must be >= 1, got {self.unlabelled_ratio} and {self.batch_ratio}."
            )
        if int(self.crop) < 0:
            raise ValueError(f"crop must be >= 0 skill transitions, got {self.crop}.")

    @property
    def pseudo_labels(self) -> bool:
        """Whether pooled pairs are pseudo-labelled."""
        return self.threshold is not None

    @property
    def active(self) -> bool:
        """Whether training differs from plain Bradley-Terry on the labels."""
        return self.pseudo_labels or self.crop > 0

    def check_segment_length(self, segment_length: int) -> None:
        """Refuse a crop that would leave no skill transition of a segment."""
        if self.crop >= segment_length:
            raise ValueError(
                f"crop {self.crop} would cut every skill transition of a {segment_length}-transition segment; "
                f"use at most {segment_length - 1}."
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def crop_masks(batch: int, length: int, crop: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Temporal crops of ``batch`` pairs of ``length``-transition segments: 0/1 masks ``(batch, length)``.

    Row ``b`` keeps a window of the same length in both segments (``length - c``, ``c`` uniform in
    ``0..crop``), each at its own uniform start; segment 0's mask is always the first returned, so
    the pair's order, and with it the label's meaning, is kept.
    """
    if not 0 <= crop < length:
        raise ValueError(f"crop must be in [0, {length - 1}] for segments of {length} transitions, got {crop}.")
    kept = length - rng.integers(0, crop + 1, size=batch)
    steps = np.arange(length)

    def windows() -> np.ndarray:
        starts = rng.integers(0, length - kept + 1)
        return ((steps >= starts[:, None]) & (steps < (starts + kept)[:, None])).astype(np.float32)

    return windows(), windows()


class UnlabelledPairs:
    """The pool of pairs drawn for pseudo-labels: both segments' states and skills, no label.

    :param obs_dim: size of a state
    :param skill_dim: size of a skill
    :param segment_length: M, skill transitions per segment
    """

    def __init__(self, obs_dim: int, skill_dim: int, segment_length: int):
        self.obs_dim, self.skill_dim, self.segment_length = int(obs_dim), int(skill_dim), int(segment_length)
        m = self.segment_length
        self._arrays = {
            "obs0": np.zeros((0, m, self.obs_dim), np.float32),
            "skills0": np.zeros((0, m, self.skill_dim), np.float32),
            "obs1": np.zeros((0, m, self.obs_dim), np.float32),
            "skills1": np.zeros((0, m, self.skill_dim), np.float32),
        }

    def add_pairs(self, pairs: list[tuple[Any, Any]]) -> None:
        """Add pairs of :class:`~sb3_skip.feedback.segment.Segment` (anything with ``obs`` and ``skills``)."""
        if not pairs:
            return
        new = {
            "obs0": np.stack([np.asarray(a.obs, np.float32) for a, _ in pairs]),
            "skills0": np.stack([np.asarray(a.skills, np.float32) for a, _ in pairs]),
            "obs1": np.stack([np.asarray(b.obs, np.float32) for _, b in pairs]),
            "skills1": np.stack([np.asarray(b.skills, np.float32) for _, b in pairs]),
        }
        m = self.segment_length
        for key, width in (
            ("obs0", self.obs_dim),
            ("skills0", self.skill_dim),
            ("obs1", self.obs_dim),
            ("skills1", self.skill_dim),
        ):
            if new[key].shape[1:] != (m, width):
                raise ValueError(f"Unlabelled {key} must have shape (n, {m}, {width}), got {new[key].shape}.")
        self._arrays = {key: np.concatenate([self._arrays[key], new[key]]) for key in self._arrays}

    def __len__(self) -> int:
        return len(self._arrays["obs0"])

    def arrays(self) -> dict[str, np.ndarray]:
        """The pool stacked: ``obs0, skills0, obs1, skills1``, each ``(N, M, .)``."""
        return dict(self._arrays)

    def state_dict(self) -> dict[str, Any]:
        return {"obs_dim": self.obs_dim, "skill_dim": self.skill_dim, "segment_length": self.segment_length, **self._arrays}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> UnlabelledPairs:
        pool = cls(state["obs_dim"], state["skill_dim"], state["segment_length"])
        pool._arrays = {key: np.asarray(state[key], np.float32) for key in pool._arrays}
        return pool


def segment_sums(rewards: th.Tensor, mask: th.Tensor | None) -> th.Tensor:
    """Per-pair sums of per-transition rewards ``(batch, M)``, over the crop's window when there is one."""
    return rewards.sum(-1) if mask is None else (rewards * mask).sum(-1)


def pseudo_label_loss(member: Any, pool: dict[str, th.Tensor], rows: th.Tensor, threshold: float, masks: Any) -> th.Tensor:
    """One member's loss on pooled pairs ``rows``: BCE to its own confident labels, zero elsewhere.

    The labels come from the member's prediction on the whole segments (no gradient); the loss is
    on the cropped ones (``masks``: the pair's crop masks, or None), averaged over all ``rows`` as
    SURF does (unconfident pairs count as zeros).
    """
    x0 = th.cat([pool["obs0"][rows], pool["skills0"][rows]], dim=-1)
    x1 = th.cat([pool["obs1"][rows], pool["skills1"][rows]], dim=-1)
    r0, r1 = member(x0).squeeze(-1), member(x1).squeeze(-1)
    with th.no_grad():
        p = th.sigmoid(r1.sum(-1) - r0.sum(-1))
        confident = (th.maximum(p, 1 - p) >= threshold).float()
        labels = (p > 0.5).float()
    mask0, mask1 = masks if masks is not None else (None, None)
    logits = segment_sums(r1, mask1) - segment_sums(r0, mask0)
    losses = th.nn.functional.binary_cross_entropy_with_logits(logits, labels, reduction="none")
    return (losses * confident).mean()
