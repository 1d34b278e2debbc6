"""Refit a skill checkpoint's prior on another dataset, its skills kept.

SkiP's skill prior p(z | s_0) (Wang et al., "Skill Preferences", CoRL 2021; SPiRL's prior, Pertsch et al.,
CoRL 2020) is fitted to the detached posterior: nothing of it reaches the posterior or the decoder. So the
data the skills are learned from and the data the prior learns *which skill comes next* from need not be
the same. They pull apart on the kitchen: a uniform order of subtasks in the demonstrations gives precise
skills from every context, but a prior that never goes from the microwave to the kettle (what tasks mk and
mkb need); an order that chains the evaluation tasks' transitions gives that prior but less precise skills
for subtasks it seldom approaches from elsewhere (docs/notebook.md, "A prior refitted on chained-order
data"). Refitting keeps the first's skills and learns the second's prior.

What is kept: posterior, decoder, normaliser, skill box (``latent_scale``), classifier, tensor for tensor
(:func:`refit_prior` checks it before writing). What is new: a prior of the same kind (one Gaussian or a
mixture of as many components), drawn fresh from ``seed`` and fitted as extraction fits it: the windows of
``dataset`` encoded by the frozen posterior, one posterior draw per window, each window weighted by the
checkpoint's own classifier under the checkpoint's weighting and sampling (no new labels: the classifier
judges the new data's trajectories), RAdam with cosine decay to 0. The checkpoint's ``prior_divergence``
is measured again on the new data.

The run keeps its state in ``<out>.run/prior-refit/`` (logs, the resumable state); an interrupted run
started again with the same settings resumes from its last saved state. ``sb3-skip extract --prior-dataset``
runs the same refit as its last phase, on the skills it has just trained.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.logger import configure
from tqdm.auto import tqdm

from sb3_skip.common.atomic import atomic_torch_save
from sb3_skip.data.dataset import load_offline_dataset
from sb3_skip.skills.checkpoint import SkillCheckpoint
from sb3_skip.skills.classifier import trajectory_scores
from sb3_skip.skills.model import SkillModel
from sb3_skip.skills.training import (
    MIN_TRAJECTORY_WEIGHT,
    check_dataset,
    cosine_learning_rate,
    read_state,
    trajectory_weights,
    upper_half_statistics,
    window_weights,
)
from sb3_skip.skills.windows import WindowSampler


@dataclass
class PriorRefitConfig:
    """Settings of one prior refit (``sb3-skip refit-prior``).

    :param skills: the skill checkpoint whose skills are kept (from ``sb3-skip extract``); ``None`` when
        the checkpoint is handed to :class:`PriorRefitter` in memory (``sb3-skip extract --prior-dataset``)
    :param dataset: dataset folder or Minari id the new prior learns from
    :param out: skill checkpoint to write
    :param steps: gradient steps of the prior
    :param batch_size: windows per step
    :param lr: RAdam's initial learning rate (cosine decay to 0 at ``steps``)
    :param seed: seeds the new prior's initialisation and the batches
    :param checkpoint_freq: the state is saved every this many steps
    :param log_freq: the loss is logged every this many steps
    :param progress: show a progress bar
    """

    skills: str | None
    dataset: str
    out: str
    steps: int = 40_000
    batch_size: int = 128
    lr: float = 1e-3
    seed: int = 0
    checkpoint_freq: int = 2_000
    log_freq: int = 100
    progress: bool = True

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 2 or self.checkpoint_freq < 1 or self.log_freq < 1:
            raise ValueError(
                f"--steps must be >= 1 and --batch-size >= 2, got {self.steps} and {self.batch_size} "
                f"(and checkpoint_freq, log_freq >= 1)."
            )
        if not self.lr > 0:
            raise ValueError(f"--lr must be > 0, got {self.lr}.")
        if self.skills is not None and Path(self.out).resolve() == Path(self.skills).resolve():
            raise ValueError(f"--out {self.out} is the checkpoint being refitted: write the refitted skills elsewhere.")

    @property
    def run_dir(self) -> Path:
        """Where logs and the resumable state live (inside an extraction's own ``OUT.run/``)."""
        return Path(str(self.out) + ".run") / "prior-refit"

    def resume_key(self) -> dict[str, Any]:
        """Settings that must match for a run to resume another's state (not the step budget)."""
        skip = {"steps", "progress", "checkpoint_freq", "log_freq", "out"}
        return {k: v for k, v in dataclasses.asdict(self).items() if k not in skip}


def _skill_tensors(model: SkillModel) -> dict[str, th.Tensor]:
    """Every tensor of the model but the prior's."""
    return {k: v.detach().clone() for k, v in model.state_dict().items() if not k.startswith("prior.")}


class PriorRefitter:
    """Fits a new prior to a checkpoint's frozen posterior on another dataset's windows.

    :param config: the run's settings
    :param checkpoint: the skills, when not read from ``config.skills`` (modified in place: its prior is replaced)
    """

    def __init__(self, config: PriorRefitConfig, checkpoint: SkillCheckpoint | None = None):
        if (checkpoint is None) == (config.skills is None):
            raise ValueError("Give the skills either as config.skills (a checkpoint file) or as a checkpoint in memory.")
        self.config = config
        self.checkpoint = SkillCheckpoint.load(config.skills) if checkpoint is None else checkpoint
        model = self.checkpoint.model
        if not isinstance(model, SkillModel):
            raise ValueError(
                f"{config.skills or 'The checkpoint'} holds a flat behaviour prior, not skills: there is no skill prior to refit."
            )
        dataset = load_offline_dataset(config.dataset)
        check_dataset(dataset)
        self.dataset = dataset
        self.sampler = WindowSampler(list(dataset), self.checkpoint.config.horizon)
        extraction = self.checkpoint.info.get("extraction", {})
        self.weighting = extraction.get("weighting", "skip" if self.checkpoint.classifier is not None else "none")
        self.temperature = float(extraction.get("temperature", 1.0))
        self.rng = np.random.default_rng(config.seed)
        th.manual_seed(config.seed)
        self._kept = _skill_tensors(model)
        model.prior = type(model.prior)(self.checkpoint.config)
        model.eval()
        self.optimizer = th.optim.RAdam(model.prior.parameters(), lr=config.lr)
        self._set_sampling(extraction.get("sampling", "weighted"))
        self.step = 0
        config.run_dir.mkdir(parents=True, exist_ok=True)
        self.logger = configure(str(config.run_dir / "logs"), ["csv", "tensorboard"])

    # ---- weighting, as the checkpoint's extraction weighted ----------------------------------------
    @property
    def _classifier_normalizer(self):
        return self.checkpoint.classifier_normalizer or self.checkpoint.normalizer

    def _set_sampling(self, sampling: str) -> None:
        """Per-trajectory sampling probabilities (None: uniform), as :class:`SkillExtractor` draws them."""
        self.trajectory_weights = None
        self.trajectory_scores = None
        if self.checkpoint.classifier is None:
            return
        self.trajectory_scores = trajectory_scores(self.checkpoint.classifier, self.sampler, self._classifier_normalizer)
        if sampling == "weighted" and self.weighting != "none":
            scores = trajectory_weights(self.trajectory_scores, self.weighting, self.temperature)
            self.trajectory_weights = np.maximum(scores, MIN_TRAJECTORY_WEIGHT)

    def window_weights(self, states: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """Each window's weight under the checkpoint's weighting."""
        return window_weights(
            self.checkpoint.classifier, self._classifier_normalizer, states, actions, self.weighting, self.temperature
        )

    def batches(self, rng: np.random.Generator, batch_size: int) -> Iterator[tuple[th.Tensor, th.Tensor, th.Tensor]]:
        """Normalised states, actions and (importance-corrected) weights of windows, endlessly."""
        p = None if self.trajectory_weights is None else self.trajectory_weights / self.trajectory_weights.sum()
        while True:
            states, actions, chosen = self.sampler.sample(batch_size, rng, probabilities=p)
            weights = self.window_weights(states, actions)
            if self.trajectory_weights is not None:
                weights = weights * th.as_tensor(1.0 / self.trajectory_weights[chosen], dtype=th.float32)
            yield self.checkpoint.normalizer(states), actions, weights

    # ---- training ----------------------------------------------------------------------------------
    def train_step(self, states: th.Tensor, actions: th.Tensor, weights: th.Tensor) -> float:
        """One gradient step of the prior on a batch of weighted windows."""
        model = self.checkpoint.model
        for group in self.optimizer.param_groups:
            group["lr"] = cosine_learning_rate(self.config.lr, self.step, self.config.steps)
        with th.no_grad():
            mean_q, log_std_q = model.posterior(states[:, : self.checkpoint.config.horizon], actions)
            z = mean_q + log_std_q.exp() * th.randn(mean_q.shape)
        model.prior.train()
        divergence = model.prior.divergence(mean_q, log_std_q, z, states[:, 0])
        loss = (weights * divergence).sum() / weights.sum().clamp_min(1e-8)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        model.prior.eval()
        return float(loss.detach())

    def measured_divergence(self, batches: int = 20) -> float:
        """Mean KL(q || p) over the upper half of the new data's windows by weight, as extraction measures
        ``prior_divergence``: windows drawn uniformly, so the importance correction of training's weighted
        draws does not lift rarely drawn noise windows into that half."""
        rng = np.random.default_rng(self.config.seed + 1)
        model, normalizer = self.checkpoint.model, self.checkpoint.normalizer
        _, divergences = upper_half_statistics(model, normalizer, self.sampler, rng, self.window_weights, batches)
        return float(divergences.mean())

    # ---- resumable state ---------------------------------------------------------------------------
    @property
    def state_path(self) -> Path:
        return self.config.run_dir / "state.pt"

    def save_state(self) -> None:
        atomic_torch_save(
            {
                "key": self.config.resume_key(),
                "step": self.step,
                "prior": self.checkpoint.model.prior.state_dict(),
                "optimizer": self.optimizer.state_dict(),
                "rng": self.rng.bit_generator.state,
                "torch_rng": th.get_rng_state(),
            },
            self.state_path,
        )

    def try_resume(self) -> bool:
        """Continue from a saved state of the same settings; True if one was found."""
        state = read_state(self.state_path, self.config.run_dir, "prior-refit")
        if state is None:
            return False
        if state.get("key") != self.config.resume_key():
            raise ValueError(
                f"{self.state_path} belongs to a refit with other settings; delete {self.config.run_dir} "
                "or choose another --out to start afresh."
            )
        self.step = state["step"]
        self.checkpoint.model.prior.load_state_dict(state["prior"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.rng.bit_generator.state = state["rng"]
        th.set_rng_state(state["torch_rng"])
        return True

    # ---- the whole run -----------------------------------------------------------------------------
    def run(self) -> SkillCheckpoint:
        """Fit (or resume) the prior, check the skills are untouched, write the checkpoint atomically."""
        start = time.perf_counter()
        resumed = self.try_resume()
        # A resumed run draws from the restored generator: the batches go on where the state left them.
        batches = self.batches(self.rng, self.config.batch_size)
        bar = tqdm(total=self.config.steps, initial=self.step, desc="prior", disable=not self.config.progress)
        while self.step < self.config.steps:
            loss = self.train_step(*next(batches))
            self.step += 1
            bar.update()
            if self.step % self.config.log_freq == 0 or self.step == self.config.steps:
                self.logger.record("prior/loss", loss)
                self.logger.record("prior/lr", self.optimizer.param_groups[0]["lr"])
                self.logger.dump(self.step)
                bar.set_postfix(loss=f"{loss:.4f}")
            if self.step % self.config.checkpoint_freq == 0:
                self.save_state()
        bar.close()
        self.save_state()
        kept = _skill_tensors(self.checkpoint.model)
        if kept.keys() != self._kept.keys() or not all(th.equal(kept[k], self._kept[k]) for k in kept):
            raise RuntimeError("The posterior or decoder changed while the prior was refitted; nothing written.")
        checkpoint = self.checkpoint
        base_divergence = checkpoint.prior_divergence
        checkpoint.prior_divergence = self.measured_divergence()
        truth = np.array([source == "expert" for source in self.sampler.sources])
        accuracy = None if self.trajectory_scores is None else float(((self.trajectory_scores > 0.5) == truth).mean())
        checkpoint.info = {
            **checkpoint.info,
            "prior_refit": {
                **{k: v for k, v in dataclasses.asdict(self.config).items() if k != "progress"},
                "dataset_ids": list(self.dataset.metadata),
                "episodes": len(self.sampler),
                "classifier_accuracy": accuracy,
                "base_prior_divergence": base_divergence,
                "resumed": resumed,
                "seconds_this_run": time.perf_counter() - start,
            },
        }
        checkpoint.save(self.config.out)
        self.logger.close()
        return checkpoint


def refit_prior(config: PriorRefitConfig, checkpoint: SkillCheckpoint | None = None) -> SkillCheckpoint:
    """Run a prior refit (see :class:`PriorRefitConfig`) and return the new checkpoint.

    :param config: the settings
    :param checkpoint: the skills, when not read from ``config.skills``
    """
    return PriorRefitter(config, checkpoint).run()
