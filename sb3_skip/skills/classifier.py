"""SkiP's trajectory classifier P_psi(structured | window), trained on a few labelled trajectories.

Wang et al., "Skill Preferences", CoRL 2021, section 4: the classifier's probability weights each
window's likelihood during skill extraction. An ensemble of MLPs over one flattened H-step window
(H + 1 states, H actions); prediction = sigmoid of the ensemble's mean logit.

The input can be the whole window (the paper's) or its actions alone. From 120 labelled trajectories
the whole-window classifier also learns which *states* the labelled random trajectories visited;
on the unlabelled ones it then scores 1-2% of random windows above 0.5 (mostly early ones, still near
the expert state they started from), and such a window costs the skill model many times an expert
window's reconstruction error. The actions alone (random uniform against smooth) separate the
classes without that shortcut (``benchmarks/bench_classifier.py``; docs/notebook.md, "Trajectory classifier").
"""

from __future__ import annotations

import numpy as np
import torch as th
from torch import nn

from sb3_skip.skills.config import CLASSIFIER_INPUTS
from sb3_skip.skills.windows import StateNormalizer, WindowSampler


class WindowClassifier(nn.Module):
    """Ensemble of MLPs that score a window as structured (1) or noisy (0).

    :param obs_dim: state size
    :param action_dim: action size
    :param horizon: H
    :param hidden: width of the two hidden layers
    :param ensemble_size: number of members (they differ by initialisation)
    :param inputs: ``actions`` (the window's H actions) or ``window`` (its H + 1 states and H actions)
    """

    def __init__(
        self, obs_dim: int, action_dim: int, horizon: int, hidden: int = 200, ensemble_size: int = 3, inputs: str = "actions"
    ):
        super().__init__()
        if inputs not in CLASSIFIER_INPUTS:
            raise ValueError(f"The classifier's inputs must be one of {CLASSIFIER_INPUTS}, got {inputs!r}.")
        self.inputs = inputs
        self.input_dim = horizon * action_dim + ((horizon + 1) * obs_dim if inputs == "window" else 0)
        self.members = nn.ModuleList(
            nn.Sequential(
                nn.Linear(self.input_dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1)
            )
            for _ in range(ensemble_size)
        )

    def logits(self, states: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """Each member's logit, shape (ensemble, B), from normalised states and actions."""
        x = actions.flatten(1) if self.inputs == "actions" else th.cat([states.flatten(1), actions.flatten(1)], dim=1)
        return th.stack([member(x).squeeze(-1) for member in self.members])

    def forward(self, states: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """P(structured | window): sigmoid of the mean logit, shape (B,)."""
        return th.sigmoid(self.logits(states, actions).mean(dim=0))


def train_classifier(
    classifier: WindowClassifier,
    sampler: WindowSampler,
    normalizer: StateNormalizer,
    labels: dict[int, int],
    steps: int,
    rng: np.random.Generator,
    batch_size: int = 256,
    lr: float = 1e-3,
    weight_decay: float = 1e-4,
    on_step=None,
) -> None:
    """Fit the classifier on windows of the labelled trajectories (BCE, Adam).

    Each batch draws half its windows from each class, so the loss does not depend on how many
    labels of each class the teacher gave.

    :param classifier: the ensemble, trained in place
    :param sampler: windows of the whole dataset
    :param normalizer: state normalisation
    :param labels: ``{episode index in sampler: 1 structured / 0 noisy}``
    :param steps: gradient steps
    :param rng: random generator (windows)
    :param on_step: optional callback ``(step, loss, accuracy)``
    """
    by_class = {c: np.array([e for e, y in labels.items() if y == c]) for c in (0, 1)}
    missing = [name for c, name in ((1, "structured"), (0, "noisy")) if len(by_class[c]) == 0]
    if missing:
        raise ValueError(
            f"The labelled trajectories contain no {' or '.join(missing)} example: the classifier needs both "
            "classes. Label more trajectories (raise --label-fraction) or add labels of that class."
        )
    optimizer = th.optim.Adam(classifier.parameters(), lr=lr, weight_decay=weight_decay)
    classifier.train()
    half = batch_size // 2
    for step in range(steps):
        batch = [sampler.sample(half, rng, episodes=by_class[c]) for c in (0, 1)]
        states = normalizer(th.cat([b[0] for b in batch]))
        actions = th.cat([b[1] for b in batch])
        target = th.cat([th.zeros(half), th.ones(half)])
        logits = classifier.logits(states, actions)
        loss = nn.functional.binary_cross_entropy_with_logits(logits, target.expand_as(logits))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if on_step is not None:
            accuracy = ((logits.mean(0) > 0).float() == target).float().mean().item()
            on_step(step, loss.item(), accuracy)
    classifier.eval()


@th.no_grad()
def trajectory_scores(
    classifier: WindowClassifier, sampler: WindowSampler, normalizer: StateNormalizer, stride: int = 5
) -> np.ndarray:
    """Mean window probability of every trajectory (a trajectory is structured when it is > 0.5)."""
    classifier.eval()
    scores = np.empty(len(sampler))
    for episode in range(len(sampler)):
        states, actions = sampler.episode_windows(episode, stride=stride)
        scores[episode] = classifier(normalizer(states), actions).mean().item()
    return scores
