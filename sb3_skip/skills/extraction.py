"""Skill extraction with feedback (SkiP phase 1): label, classify, then fit weighted skills.

Wang et al. "Skill Preferences", CoRL 2021, Algorithm 1 (lines 1-8): a teacher labels a few
trajectories structured or noisy; a classifier P_psi learns that judgement; the skill model is
trained with each window's loss multiplied by its weight ``w = P_psi(structured | window)``
(``skip``), ``exp(w / T)`` (the paper's derivation, ``exp``) or 1 (``none``, the ablation without
feedback). The oracle's skills use expert trajectories only: a dataset filter, not a weighting.

With ``sampling="weighted"`` trajectories are drawn in proportion to their classifier score and
each window's weight is divided by that score: an importance-sampled estimate of the same weighted
objective, in which a batch is not half made of noise windows that weigh ~0.

With ``prior_dataset`` the prior learns from another dataset: the skill model trains without its prior
term, then :mod:`sb3_skip.skills.prior_refit` fits the prior on that dataset with the skills frozen.

The run keeps its state in ``<out>.run/`` (labels, training state, logs); an interrupted run
started again with the same settings resumes from its last training-state checkpoint.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.logger import configure
from tqdm.auto import tqdm

from sb3_skip.common.atomic import atomic_torch_save
from sb3_skip.data.dataset import load_offline_dataset
from sb3_skip.envs.kitchen import ACTION_DIM, OBS_DIM, POSITION_OBS_INDICES
from sb3_skip.feedback.labels import LABELS, TrajectoryLabelStore
from sb3_skip.feedback.trajectory_teacher import SourceTeacher
from sb3_skip.skills.checkpoint import SkillCheckpoint
from sb3_skip.skills.classifier import WindowClassifier, train_classifier, trajectory_scores
from sb3_skip.skills.config import ExtractionConfig
from sb3_skip.skills.model import SkillModelConfig, build_model
from sb3_skip.skills.prior_refit import PriorRefitConfig, refit_prior
from sb3_skip.skills.training import (
    MIN_TRAJECTORY_WEIGHT,
    check_dataset,
    cosine_learning_rate,
    read_state,
    trajectory_weights,
    upper_half_statistics,
    window_weights,
)
from sb3_skip.skills.windows import StateNormalizer, WindowSampler


def _decoder_state(config: ExtractionConfig) -> tuple[int, ...] | None:
    """The state indices the closed-loop decoder sees; ``None`` (all) for ``full``, and for models
    without a closed-loop decoder, where ``--decoder-state`` has nothing to select."""
    if config.decoder_state == "positions" and config.decoder == "closed_loop" and config.kind == "skills":
        return POSITION_OBS_INDICES
    return None


class SkillExtractor:
    """Runs one extraction: labels, classifier, weighted skill model, checkpoint.

    :param config: the run's settings
    """

    def __init__(self, config: ExtractionConfig):
        self.config = config
        self.rng = np.random.default_rng(config.seed)
        th.manual_seed(config.seed)
        dataset = load_offline_dataset(config.dataset, expert_dataset=config.expert_dataset)
        check_dataset(dataset)
        self.dataset = dataset
        episodes = dataset.select("expert") if config.expert_only else list(dataset)
        self.sampler = WindowSampler(episodes, config.horizon)
        # The classifier sees all the data; the skill model's statistics are refitted, weighted like
        # its loss, once the classifier has scored the trajectories (see _fit_skill_normalizer).
        self.classifier_normalizer = StateNormalizer.fit(self.sampler.observations.numpy())
        self.normalizer = self.classifier_normalizer
        self.model_config = SkillModelConfig(
            obs_dim=OBS_DIM,
            action_dim=ACTION_DIM,
            horizon=config.horizon,
            latent_dim=config.latent_dim,
            decoder=config.decoder,
            decoder_state=_decoder_state(config),
            kind=config.kind,
            beta=config.beta,
            hidden=config.hidden,
            posterior=config.posterior,
            prior_components=config.prior_components,
        )
        self.model = build_model(self.model_config)
        self.optimizer = th.optim.RAdam(self.model.parameters(), lr=config.lr)
        self.classifier: WindowClassifier | None = None
        #: The labels the classifier was trained on, ``{episode index in sampler: 1 / 0}``.
        self.labels: dict[int, int] = {}
        # Per-trajectory sampling weights (None: uniform sampling); set once the classifier has scored.
        self._set_trajectory_weights(None)
        self.metrics: dict[str, Any] = {}
        self.step = 0
        config.run_dir.mkdir(parents=True, exist_ok=True)
        self.logger = configure(str(config.run_dir / "logs"), ["csv", "tensorboard"])

    # ---- phase 1: labels and classifier ----------------------------------------------------------
    def _labels(self) -> dict[int, int]:
        store = TrajectoryLabelStore(self.config.label_path)
        if self.config.teacher == "simulated":
            SourceTeacher().label_fraction(self.dataset, store, self.config.label_fraction, self.config.seed)
        given = store.labels()
        index = {episode_id: i for i, episode_id in enumerate(self.sampler.episode_ids)}
        labels = {index[e]: LABELS[label] for e, label in given.items() if e in index}
        if not labels:
            raise ValueError(
                f"No labels for this dataset in {self.config.label_path}: use --teacher simulated or label trajectories first."
            )
        return labels

    def train_classifier(self) -> None:
        """Label trajectories, fit the classifier, measure it on the unlabelled trajectories."""
        labels = self.labels = self._labels()
        self.classifier = WindowClassifier(OBS_DIM, ACTION_DIM, self.config.horizon, inputs=self.config.classifier_input)
        bar = tqdm(total=self.config.classifier_steps, desc="classifier", disable=not self.config.progress)

        def on_step(step: int, loss: float, accuracy: float) -> None:
            bar.update()
            if step % self.config.log_freq == 0:
                self.logger.record("classifier/loss", loss)
                self.logger.record("classifier/train_accuracy", accuracy)
                self.logger.dump(step)

        train_classifier(
            self.classifier,
            self.sampler,
            self.classifier_normalizer,
            labels,
            self.config.classifier_steps,
            self.rng,
            on_step=on_step,
        )
        bar.close()
        unlabelled = np.array([e for e in range(len(self.sampler)) if e not in labels])
        truth = np.array([self.sampler.sources[e] == "expert" for e in range(len(self.sampler))])
        scores = trajectory_scores(self.classifier, self.sampler, self.classifier_normalizer)
        self._fit_skill_normalizer(scores)
        self.metrics["labels"] = {"structured": int(sum(labels.values())), "noisy": int(len(labels) - sum(labels.values()))}
        if len(unlabelled):
            accuracy = float(((scores[unlabelled] > 0.5) == truth[unlabelled]).mean())
            self.metrics["classifier_accuracy_unlabelled"] = accuracy
            self.logger.record("classifier/accuracy_unlabelled", accuracy)
        self.logger.dump(self.config.classifier_steps)

    def _fit_skill_normalizer(self, scores: np.ndarray) -> None:
        """Skill-model state statistics weighted by each trajectory's classifier score.

        With unweighted statistics the random trajectories (which the weighted loss ignores)
        set the scale of every joint, and the expert states the skills must resolve get squeezed.
        """
        weights = trajectory_weights(scores, self.config.weighting, self.config.temperature)
        self.normalizer = StateNormalizer.fit(self.sampler.observations.numpy(), self.sampler.per_state(weights))
        if self.config.sampling == "weighted":
            # The floor keeps every trajectory reachable and bounds the importance ratio w / weight.
            self._set_trajectory_weights(np.maximum(np.asarray(weights, dtype=np.float64), MIN_TRAJECTORY_WEIGHT))

    def _set_trajectory_weights(self, weights: np.ndarray | None) -> None:
        self.trajectory_weights = weights
        self._trajectory_p = None if weights is None else weights / weights.sum()  # drawn from at every step

    # ---- phase 2: weighted skill model -----------------------------------------------------------
    def sample_batch(self) -> tuple[th.Tensor, th.Tensor, th.Tensor, np.ndarray]:
        """A training batch: states, actions, each window's weight (importance-corrected when sampling
        is weighted) and each window's trajectory index."""
        if self.trajectory_weights is None:
            states, actions, chosen = self.sampler.sample(self.config.batch_size, self.rng)
            return states, actions, self.window_weights(states, actions), chosen
        states, actions, chosen = self.sampler.sample(self.config.batch_size, self.rng, probabilities=self._trajectory_p)
        # E over trajectories drawn with p of w / p is the uniform draw's w, up to a constant that the
        # weighted mean below cancels.
        ratio = th.as_tensor(1.0 / self.trajectory_weights[chosen], dtype=th.float32)
        return states, actions, self.window_weights(states, actions) * ratio, chosen

    def window_weights(self, states: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """The weight of each window under the configured weighting."""
        return window_weights(
            self.classifier, self.classifier_normalizer, states, actions, self.config.weighting, self.config.temperature
        )

    def learning_rate(self, step: int) -> float:
        """The skill model's learning rate at gradient step ``step`` (0-based) under the schedule."""
        if self.config.lr_schedule == "constant":
            return self.config.lr
        return cosine_learning_rate(self.config.lr, step, self.config.steps)

    def train_step(self) -> dict[str, float]:
        """One gradient step on a batch of weighted windows."""
        for group in self.optimizer.param_groups:
            group["lr"] = self.learning_rate(self.step)
        states, actions, weights, _ = self.sample_batch()
        self.model.train()
        if self.config.prior_dataset is None:
            terms = self.model.losses(self.normalizer(states), actions)
        else:  # the prior learns from the other dataset once the skills are trained (run)
            terms = self.model.losses(self.normalizer(states), actions, fit_prior=False)
        # A weighted mean: the step size does not shrink with the share of low-weight windows in
        # the batch (a plain mean of w * loss would halve it on half-noisy data).
        loss = (weights * self.model.window_loss(terms)).sum() / weights.sum().clamp_min(1e-8)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        logged = {name: float((weights * value.detach()).sum() / weights.sum().clamp_min(1e-8)) for name, value in terms.items()}
        logged.update(loss=float(loss.detach()), mean_weight=float(weights.mean()), lr=self.optimizer.param_groups[0]["lr"])
        return logged

    # ---- resumable state ---------------------------------------------------------------------------
    @property
    def state_path(self) -> Path:
        return self.config.run_dir / "state.pt"

    def save_state(self) -> None:
        atomic_torch_save(
            {
                "key": self.config.resume_key(),
                "step": self.step,
                "model": self.model.state_dict(),
                "optimizer": self.optimizer.state_dict(),
                "classifier": None if self.classifier is None else self.classifier.state_dict(),
                "normalizer": self.normalizer.state_dict(),
                "trajectory_weights": self.trajectory_weights,
                "metrics": self.metrics,
                "rng": self.rng.bit_generator.state,
                "torch_rng": th.get_rng_state(),
            },
            self.state_path,
        )

    def try_resume(self) -> bool:
        """Continue from a saved training state of the same settings; True if one was found."""
        state = read_state(self.state_path, self.config.run_dir, "extraction")
        if state is None:
            return False
        # A setting missing from a saved state ran at its default.
        saved = {**ExtractionConfig(dataset="", out="").resume_key(), **state["key"]}
        if saved != self.config.resume_key():
            raise ValueError(
                f"{self.state_path} belongs to an extraction with other settings; delete {self.config.run_dir} "
                "or choose another --out to start afresh."
            )
        self.step = state["step"]
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        if state["classifier"] is not None:
            self.classifier = WindowClassifier(OBS_DIM, ACTION_DIM, self.config.horizon, inputs=self.config.classifier_input)
            self.classifier.load_state_dict(state["classifier"])
            self.classifier.eval()
        if "normalizer" in state:
            self.normalizer = StateNormalizer.from_state_dict(state["normalizer"])
        self._set_trajectory_weights(state.get("trajectory_weights"))
        self.metrics = state["metrics"]
        self.rng.bit_generator.state = state["rng"]
        th.set_rng_state(state["torch_rng"])
        return True

    # ---- the whole run ---------------------------------------------------------------------------
    def skill_statistics(self, quantile: float = 0.99, batches: int = 20) -> tuple[np.ndarray | None, float | None]:
        """The skill action box's scale and the data's divergence from the prior, over weighted windows.

        :return: the per-dimension ``quantile`` of |posterior mean| (the box scale) and the mean
            KL(q(z | window) || p(z | s_0)) summed over dimensions; ``(None, None)`` for a flat prior
        """
        if self.config.kind != "skills":
            return None, None
        self.model.eval()
        means, divergences = upper_half_statistics(self.model, self.normalizer, self.sampler, self.rng, self.window_weights)
        return np.quantile(means, quantile, axis=0), float(divergences.mean())

    def run(self) -> SkillCheckpoint:
        """Train (or resume) and write the final checkpoint atomically."""
        start = time.perf_counter()
        resumed = self.try_resume()
        if self.config.weighting != "none" and self.classifier is None:
            self.train_classifier()
            self.save_state()
        bar = tqdm(total=self.config.steps, initial=self.step, desc="skill model", disable=not self.config.progress)
        while self.step < self.config.steps:
            logged = self.train_step()
            self.step += 1
            bar.update()
            if self.step % self.config.log_freq == 0 or self.step == self.config.steps:
                for name, value in logged.items():
                    self.logger.record(f"skills/{name}", value)
                self.logger.dump(self.step)
                bar.set_postfix(loss=f"{logged['loss']:.4f}")
            if self.step % self.config.checkpoint_freq == 0:
                self.save_state()
        bar.close()
        self.save_state()
        self.model.eval()
        latent_scale, prior_divergence = self.skill_statistics()
        checkpoint = SkillCheckpoint(
            config=self.model_config,
            model=self.model,
            normalizer=self.normalizer,
            classifier=self.classifier if self.config.weighting != "none" else None,
            classifier_normalizer=self.classifier_normalizer if self.normalizer is not self.classifier_normalizer else None,
            latent_scale=latent_scale,
            prior_divergence=prior_divergence,
            info={
                "extraction": {k: v for k, v in dataclasses.asdict(self.config).items() if k != "progress"},
                "dataset_ids": list(self.dataset.metadata),
                "episodes": len(self.sampler),
                "metrics": self.metrics,
                "resumed": resumed,
                "seconds_this_run": time.perf_counter() - start,
            },
        )
        self.logger.close()
        if self.config.prior_dataset is None:
            checkpoint.save(self.config.out)
            return checkpoint
        return self.fit_prior_on_other_data(checkpoint)

    # ---- phase 3 (with prior_dataset): the prior on the other dataset ------------------------------
    def fit_prior_on_other_data(self, checkpoint: SkillCheckpoint) -> SkillCheckpoint:
        """Fit the prior on ``prior_dataset`` with the skills just trained frozen; write the checkpoint."""
        refit = PriorRefitConfig(
            skills=None,
            dataset=self.config.prior_dataset,
            out=self.config.out,
            steps=self.config.steps,
            batch_size=self.config.batch_size,
            lr=self.config.lr,
            seed=self.config.seed,
            progress=self.config.progress,
        )
        return refit_prior(refit, checkpoint)


def extract_skills(config: ExtractionConfig) -> SkillCheckpoint:
    """Run an extraction (see :class:`ExtractionConfig`) and return its checkpoint."""
    return SkillExtractor(config).run()
