"""Settings of a skill extraction run; free of heavy imports so the CLI's ``--help`` stays fast."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

WEIGHTINGS = ("skip", "exp", "none")
SAMPLINGS = ("weighted", "uniform")
#: What the extraction classifier sees of a window: its H actions, or its H + 1 states too.
CLASSIFIER_INPUTS = ("actions", "window")
#: Skill-model learning-rate schedules: constant, or cosine decay from ``lr`` to 0 over ``steps``.
LR_SCHEDULES = ("constant", "cosine")
#: What the closed-loop decoder sees of the state: the joint positions, or the whole observation.
DECODER_STATES = ("positions", "full")
#: Posterior networks: SPiRL's LSTM, or an MLP on the flattened window (sb3_skip.skills.model: why).
POSTERIORS = ("lstm", "mlp")


@dataclass
class ExtractionConfig:
    """Settings of one extraction run (``sb3-skip extract``).

    :param dataset: dataset folder or Minari id
    :param out: path of the skill checkpoint to write
    :param weighting: ``skip``, ``exp`` or ``none``
    :param temperature: T of the ``exp`` weighting
    :param sampling: ``weighted`` draws trajectories in proportion to their classifier weight and
        divides each window's weight by it: the same weighted objective, but batches of structured
        windows, so SkiP fits the expert windows as often as the expert-only oracle does;
        ``uniform`` draws trajectories uniformly (on half-noisy data about half of each batch is
        noise of weight ~0, which halves the effective batch). No effect with ``none`` weighting.
    :param label_fraction: share of trajectories the simulated teacher labels
    :param teacher: ``simulated`` (labels from the recorded source) or ``store`` (only labels already
        in the label store, e.g. given by a person)
    :param labels: label store path; default ``<out>.run/labels.db``
    :param expert_only: train on expert trajectories only (the oracle's skills)
    :param expert_dataset: another dataset (e.g. ``D4RL/kitchen/mixed-v2``) added as expert part
    :param kind: ``skills`` or ``flat`` (single-step behaviour prior)
    :param decoder: ``closed_loop`` or ``open_loop``
    :param decoder_state: what the closed-loop decoder sees of the state: ``positions`` (robot and
        object joint positions, without the velocities; see :mod:`sb3_skip.skills.model` for why)
        or ``full`` (the whole observation)
    :param posterior: the posterior network, ``mlp`` (on the flattened window, twice as wide and
        faster to train; see :mod:`sb3_skip.skills.model`) or ``lstm`` (SPiRL's); no effect with
        ``kind="flat"``, which has no posterior
    :param prior_components: the skill prior's mixture components: 1 is SPiRL's diagonal Gaussian,
        K > 1 a mixture of K (see :mod:`sb3_skip.skills.model`; PriorSAC takes either). The default 7
        is one per kitchen subtask that can come first; no effect with ``kind="flat"``
    :param prior_dataset: another dataset the skill prior learns from instead (``None``: the prior learns
        from ``dataset``). The skill model then trains without its prior term (the prior is fitted to the
        detached posterior, so the posterior and decoder come out the same, bit for bit), and a last phase
        fits the prior on this dataset's windows with the skills frozen, weighted by this extraction's
        classifier (:mod:`sb3_skip.skills.prior_refit`; ``sb3-skip refit-prior`` does it to a saved
        checkpoint). No effect on ``kind="flat"``, which has no skill prior (refused)
    :param steps: skill-model gradient steps
    :param classifier_steps: classifier gradient steps
    :param classifier_input: what the classifier sees of a window: ``actions`` or ``window`` (states
        and actions, the paper's; see :mod:`sb3_skip.skills.classifier` for why not the default)
    :param batch_size: windows per skill-model step
    :param lr: skill-model learning rate (RAdam)
    :param lr_schedule: ``constant`` or ``cosine`` (decay to 0 at ``steps``): at a constant rate
        the skills' fidelity swings between checkpoints, so where training stops picks a random
        point of the swing; the decay settles the last steps
    :param beta: KL weight
    :param hidden: width of the skill model's hidden layers (encoder, decoder, prior)
    :param horizon: H
    :param latent_dim: size of z
    :param seed: seed of labels, sampling and initialisation
    :param checkpoint_freq: training state is saved every this many steps
    :param log_freq: losses are logged every this many steps
    :param progress: show progress bars
    """

    dataset: str
    out: str
    weighting: str = "skip"
    temperature: float = 1.0
    sampling: str = "weighted"
    label_fraction: float = 0.1
    teacher: str = "simulated"
    labels: str | None = None
    expert_only: bool = False
    expert_dataset: str | None = None
    kind: str = "skills"
    decoder: str = "closed_loop"
    decoder_state: str = "positions"
    posterior: str = "mlp"
    prior_components: int = 7
    prior_dataset: str | None = None
    steps: int = 40_000
    classifier_steps: int = 1_000
    classifier_input: str = "actions"
    batch_size: int = 128
    lr: float = 1e-3
    lr_schedule: str = "cosine"
    beta: float = 1e-4
    hidden: int = 128
    horizon: int = 10
    latent_dim: int = 10
    seed: int = 0
    checkpoint_freq: int = 1_000
    log_freq: int = 100
    progress: bool = True

    def __post_init__(self) -> None:
        if self.weighting not in WEIGHTINGS:
            raise ValueError(f"--weighting must be one of {WEIGHTINGS}, got {self.weighting!r}.")
        if self.sampling not in SAMPLINGS:
            raise ValueError(f"--sampling must be one of {SAMPLINGS}, got {self.sampling!r}.")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"--lr-schedule must be one of {LR_SCHEDULES}, got {self.lr_schedule!r}.")
        if self.decoder_state not in DECODER_STATES:
            raise ValueError(f"--decoder-state must be one of {DECODER_STATES}, got {self.decoder_state!r}.")
        if self.posterior not in POSTERIORS:
            raise ValueError(f"--posterior must be one of {POSTERIORS}, got {self.posterior!r}.")
        if isinstance(self.prior_components, bool) or not isinstance(self.prior_components, int) or self.prior_components < 1:
            raise ValueError(f"--prior-components must be an integer >= 1, got {self.prior_components!r}.")
        if self.classifier_input not in CLASSIFIER_INPUTS:
            raise ValueError(f"--classifier-input must be one of {CLASSIFIER_INPUTS}, got {self.classifier_input!r}.")
        if self.teacher not in ("simulated", "store"):
            raise ValueError(f"--teacher must be 'simulated' or 'store', got {self.teacher!r}.")
        if self.temperature <= 0:
            raise ValueError(f"--temperature must be > 0, got {self.temperature}.")
        if self.expert_only and self.weighting != "none":
            raise ValueError("--expert-only trains on expert trajectories alone (the oracle): use it with --weighting none.")
        if self.beta < 0 or self.hidden < 1:
            raise ValueError(f"--beta must be >= 0 and --hidden >= 1, got {self.beta} and {self.hidden}.")
        if self.prior_dataset is not None and self.kind != "skills":
            raise ValueError("--prior-dataset refits a skill prior: the flat model (--model flat) has none.")
        if self.steps < 1 or self.batch_size < 2:
            raise ValueError("--steps must be >= 1 and the batch size >= 2.")

    @property
    def run_dir(self) -> Path:
        """Where labels, logs and the resumable training state live."""
        return Path(str(self.out) + ".run")

    @property
    def label_path(self) -> Path:
        return Path(self.labels) if self.labels else self.run_dir / "labels.db"

    def resume_key(self) -> dict[str, Any]:
        """Settings that must match for a run to resume another's state (not the step budget)."""
        skip = {"steps", "progress", "checkpoint_freq", "log_freq", "out", "labels"}
        return {k: v for k, v in dataclasses.asdict(self).items() if k not in skip}
