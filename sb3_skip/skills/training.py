"""What skill extraction and the prior refit share: the dataset check, the learning-rate schedule, the
classifier's weights of windows and trajectories, the prior's divergence over weighted windows and the
reading of a resumable state."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from sb3_skip.common.atomic import torch_load
from sb3_skip.data.dataset import OfflineDataset
from sb3_skip.envs.kitchen import ACTION_DIM, OBS_DIM
from sb3_skip.skills.windows import StateNormalizer, WindowSampler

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


def window_weights(
    classifier: th.nn.Module | None,
    normalizer: StateNormalizer,
    states: th.Tensor,
    actions: th.Tensor,
    weighting: str,
    temperature: float,
) -> th.Tensor:
    """Each window's weight: the classifier's probability (``skip``), exp(p / T) (``exp``) or 1 (``none``).

    :param classifier: the trajectory classifier (``None``: every window weighs 1)
    :param normalizer: the classifier's state normalisation
    """
    if weighting == "none" or classifier is None:
        return th.ones(states.shape[0])
    with th.no_grad():
        w = classifier(normalizer(states), actions)
    return th.exp(w / temperature) if weighting == "exp" else w


def trajectory_weights(scores: np.ndarray, weighting: str, temperature: float) -> np.ndarray:
    """A trajectory's weight from its classifier score, under the same weighting as its windows'."""
    return th.exp(th.as_tensor(scores) / temperature).numpy() if weighting == "exp" else scores


def upper_half_statistics(
    model: th.nn.Module,
    normalizer: StateNormalizer,
    sampler: WindowSampler,
    rng: np.random.Generator,
    weights_of: Callable[[th.Tensor, th.Tensor], th.Tensor],
    batches: int = 20,
) -> tuple[np.ndarray, np.ndarray]:
    """|posterior mean| and KL(q(z | window) || p(z | s_0)) of uniformly drawn windows, those in the upper half by weight.

    :param model: the skill model (posterior and prior)
    :param normalizer: its state normalisation
    :param sampler: the windows
    :param rng: draws 256 windows per batch
    :param weights_of: ``(states, actions) -> weights`` of the raw windows (all alike without feedback:
        then every window is kept)
    :return: the kept windows' |posterior means| (N, latent) and divergences summed over dimensions (N,)
    """
    horizon = model.config.horizon
    means, divergences, weights = [], [], []
    for _ in range(batches):
        states, actions, _ = sampler.sample(256, rng)
        with th.no_grad():
            normalized = normalizer(states)
            mean_q, log_std_q = model.posterior(normalized[:, :horizon], actions)
        means.append(mean_q.abs())
        divergences.append(model.prior_divergence(mean_q, log_std_q, normalized[:, 0]))
        weights.append(weights_of(states, actions))
    means, divergences, weights = th.cat(means).numpy(), th.cat(divergences).numpy(), th.cat(weights).numpy()
    keep = weights >= np.quantile(weights, 0.5)
    return means[keep], divergences[keep]
