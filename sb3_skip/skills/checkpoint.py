"""Self-describing skill checkpoints: config, normalisation, classifier, model, library versions.

One file, written atomically (temporary file, fsync, rename), loadable without the dataset.
"""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces

from sb3_skip.common.atomic import atomic_torch_save, torch_load
from sb3_skip.skills.classifier import WindowClassifier
from sb3_skip.skills.model import SkillModelConfig, build_model
from sb3_skip.skills.windows import StateNormalizer

#: Version of the checkpoint layout.
FORMAT_VERSION = 1


def library_versions() -> dict[str, str]:
    """Versions of the libraries that shaped a checkpoint."""
    import gymnasium
    import mujoco
    import stable_baselines3

    import sb3_skip

    return {
        "sb3_skip": sb3_skip.__version__,
        "torch": th.__version__,
        "numpy": np.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gymnasium.__version__,
        "mujoco": mujoco.__version__,
        "python": platform.python_version(),
    }


@dataclass
class SkillCheckpoint:
    """A trained skill model with everything needed to run it.

    :param config: the model's config
    :param model: the skill model (or behaviour prior), in eval mode
    :param normalizer: the state normalisation it was trained with
    :param classifier: the trajectory classifier used for weighting (None for ``none`` weighting)
    :param classifier_normalizer: the classifier's state normalisation (statistics of all the data),
        when it differs from the skill model's (weighted) one
    :param latent_scale: per-dimension scale of skill actions (a high quantile of |posterior mean|)
    :param prior_divergence: mean KL(q(z | window) || p(z | s_0)) over the weighted training windows,
        in nats: how far from the prior the data's own skills lie (PriorSAC's ``target_divergence="auto"``)
    :param info: extraction settings, metrics and library versions
    """

    config: SkillModelConfig
    model: th.nn.Module
    normalizer: StateNormalizer
    classifier: WindowClassifier | None = None
    latent_scale: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)
    classifier_normalizer: StateNormalizer | None = None
    prior_divergence: float | None = None

    def save(self, path: str | os.PathLike) -> Path:
        """Write the checkpoint atomically."""
        payload = {
            "format": "sb3_skip.skills",
            "format_version": FORMAT_VERSION,
            "config": self.config.to_dict(),
            "model": self.model.state_dict(),
            "normalizer": self.normalizer.state_dict(),
            "classifier": None if self.classifier is None else self.classifier.state_dict(),
            "classifier_inputs": None if self.classifier is None else self.classifier.inputs,
            "latent_scale": None if self.latent_scale is None else np.asarray(self.latent_scale),
            "classifier_normalizer": None if self.classifier_normalizer is None else self.classifier_normalizer.state_dict(),
            "prior_divergence": None if self.prior_divergence is None else float(self.prior_divergence),
            "info": {**self.info, "versions": library_versions()},
        }
        return atomic_torch_save(payload, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> SkillCheckpoint:
        """Read a checkpoint written by :meth:`save`."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"No skill checkpoint at {path}; run `sb3-skip extract` to make one.")
        try:
            payload = torch_load(path)
        except Exception as error:  # a truncated or foreign file
            raise ValueError(f"{path} is not a readable skill checkpoint ({error}).") from error
        if not isinstance(payload, dict) or payload.get("format") != "sb3_skip.skills":
            raise ValueError(f"{path} is not an sb3_skip skill checkpoint.")
        if payload["format_version"] > FORMAT_VERSION:
            raise ValueError(
                f"{path} has checkpoint format {payload['format_version']}; this sb3_skip reads up to {FORMAT_VERSION}."
            )
        config = SkillModelConfig(**payload["config"])
        model = build_model(config)
        model.load_state_dict(payload["model"])
        model.eval()
        classifier = None
        if payload["classifier"] is not None:
            # Checkpoints from before the choice of inputs existed hold whole-window classifiers.
            inputs = payload.get("classifier_inputs") or "window"
            classifier = WindowClassifier(config.obs_dim, config.action_dim, config.horizon, inputs=inputs)
            classifier.load_state_dict(payload["classifier"])
            classifier.eval()
        scale = payload.get("latent_scale")
        cls_norm = payload.get("classifier_normalizer")
        return cls(
            config,
            model,
            StateNormalizer.from_state_dict(payload["normalizer"]),
            classifier,
            scale,
            payload["info"],
            None if cls_norm is None else StateNormalizer.from_state_dict(cls_norm),
            payload.get("prior_divergence"),  # absent from a checkpoint whose extraction did not measure it
        )

    def check_compatible(self, observation_space: spaces.Space, action_space: spaces.Space) -> None:
        """Fail clearly when an env's spaces differ from those the skills were trained on.

        :raises ValueError: naming the sizes that differ
        """
        problems = []
        obs_shape = getattr(observation_space, "shape", None)
        act_shape = getattr(action_space, "shape", None)
        if obs_shape != (self.config.obs_dim,):
            problems.append(f"observation size {obs_shape} != {(self.config.obs_dim,)} of the checkpoint")
        if act_shape != (self.config.action_dim,):
            problems.append(f"action size {act_shape} != {(self.config.action_dim,)} of the checkpoint")
        if problems:
            raise ValueError(
                "The skill checkpoint does not fit this env: "
                + "; ".join(problems)
                + ". Extract skills from data of this env (`sb3-skip extract`) or use the matching env."
            )
