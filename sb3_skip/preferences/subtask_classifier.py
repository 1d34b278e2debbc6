"""A learned sparse reward: an ensemble classifier of which ordered subtasks a state has completed.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021, section 5 (ablation "SkiP with a learned sparse
reward"): instead of preferences, the teacher says whether a (sub)task has been solved, a reward
classifier is learned from these answers, and a high-level transition ``(s_t, z, s_{t+H})`` is
rewarded 1 when a subtask has been completed and 0 otherwise, with the same number of queries.

A label is one state and the teacher's stage there: the number of leading subtasks of the task
completed (D4RL's prefix rule). The classifier has one sigmoid output per subtask (target 1 for the
first ``stage`` subtasks); the ensemble mean probability thresholded at 0.5 and counted with the
prefix rule (a subtask counts only when every earlier one does) is the predicted stage, and the
reward of ``s --z--> s'`` is ``max(0, stage(s') - stage(s))``: 1 per newly completed subtask,
like the true reward, but learned. Before any label the output layer is zero with a bias of a
small completion prior, so the initial model rewards nothing. Subtasks are rarely completed in the
query pool, so the loss and the early-stopping accuracy are balanced over the true stages.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch as th
from torch import nn
from torch.nn import functional as F

from sb3_skip.preferences.reward_model import LearnedReward, TrainResult, hidden_layers

#: The initial model's probability that a subtask is completed (below 0.5: nothing is rewarded).
INITIAL_COMPLETION_PROBABILITY = 0.02


def completion_targets(stages: Any, n_subtasks: int) -> np.ndarray:
    """Per state, 1 for each of the first ``stage`` subtasks, else 0: shape ``(*batch, n_subtasks)``."""
    return (np.arange(n_subtasks) < np.asarray(stages)[..., None]).astype(np.float32)


def prefix_stages(done: th.Tensor) -> th.Tensor:
    """The prefix rule: leading ``True`` entries along the last axis (subtasks), as int64."""
    return th.cumprod(done.long(), dim=-1).sum(-1)


def stage_weights(stages: np.ndarray) -> np.ndarray:
    """Per state ``1 / (present stages x states of its stage)``: they sum to 1, each stage to the same share."""
    values, inverse, counts = np.unique(stages, return_inverse=True, return_counts=True)
    return (1.0 / (len(values) * counts[inverse])).astype(np.float32)


class SubtaskLabels:
    """The classifier's training set: queried states and the teacher's stage at each.

    :param obs_dim: size of a state
    :param n_subtasks: the task's number of ordered subtasks
    """

    def __init__(self, obs_dim: int, n_subtasks: int):
        self.obs_dim, self.n_subtasks = int(obs_dim), int(n_subtasks)
        self._obs: list[np.ndarray] = []
        self._stages: list[int] = []

    def add(self, obs: np.ndarray, stage: int) -> None:
        """Add one state and its stage (leading subtasks completed, 0 ... ``n_subtasks``)."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.shape != (self.obs_dim,):
            raise ValueError(f"A labelled state must have shape ({self.obs_dim},), got {obs.shape}.")
        if int(stage) != stage or not 0 <= stage <= self.n_subtasks:
            raise ValueError(f"A stage must be an integer in [0, {self.n_subtasks}], got {stage!r}.")
        self._obs.append(obs)
        self._stages.append(int(stage))

    def __len__(self) -> int:
        return len(self._stages)

    def arrays(self) -> dict[str, np.ndarray]:
        """All entries stacked: ``obs`` (N, obs_dim) and ``stages`` (N,)."""
        obs = np.stack(self._obs) if self._obs else np.zeros((0, self.obs_dim), dtype=np.float32)
        return {"obs": obs, "stages": np.asarray(self._stages, dtype=np.int64)}

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to rebuild the set (for a resumable state file)."""
        return {"obs_dim": self.obs_dim, "n_subtasks": self.n_subtasks, **self.arrays()}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> SubtaskLabels:
        labels = cls(state["obs_dim"], state["n_subtasks"])
        for obs, stage in zip(state["obs"], state["stages"]):
            labels.add(obs, int(stage))
        return labels


class SubtaskClassifier(LearnedReward):
    """An ensemble of classifiers p(subtask i completed | s) and the sparse reward they give (module docstring).

    :param obs_dim: size of a state
    :param n_subtasks: the task's number of ordered subtasks
    :param kwargs: ``n_members``, ``hidden``, ``n_layers``, ``learning_rate``, ``seed``, ``device``, as
        :class:`~sb3_skip.preferences.reward_model.LearnedReward`'s
    """

    shape_keys = ("obs_dim", "n_subtasks", *LearnedReward.shape_keys)

    def __init__(self, obs_dim: int, n_subtasks: int, **kwargs: Any):
        self._check_positive(obs_dim=obs_dim, n_subtasks=n_subtasks)
        self.obs_dim, self.n_subtasks = int(obs_dim), int(n_subtasks)
        super().__init__(**kwargs)

    def _member(self) -> nn.Module:
        head = nn.Linear(self.hidden, self.n_subtasks)
        # No reward before the first label: every state starts out "nothing completed".
        nn.init.zeros_(head.weight)
        p = INITIAL_COMPLETION_PROBABILITY
        nn.init.constant_(head.bias, math.log(p / (1.0 - p)))
        return nn.Sequential(*hidden_layers(self.obs_dim, self.hidden, self.n_layers), head)

    @property
    def config(self) -> dict[str, Any]:
        return {"obs_dim": self.obs_dim, "n_subtasks": self.n_subtasks, **super().config}

    # ------------------------------------------------------------------ predictions

    def _states(self, obs: Any) -> th.Tensor:
        obs = th.as_tensor(np.asarray(obs), dtype=th.float32, device=self.device)
        if obs.ndim < 1 or obs.shape[-1] != self.obs_dim:
            raise ValueError(f"States must end in dimension {self.obs_dim}, got shape {tuple(obs.shape)}.")
        return obs

    def member_logits(self, obs: Any) -> th.Tensor:
        """Each member's completion logits, shape ``(n_members, *batch, n_subtasks)`` (with gradients)."""
        x = self._states(obs)
        return th.stack([member(x) for member in self.members])

    def _mean_probabilities(self, chunk: th.Tensor) -> th.Tensor:
        return th.stack([th.sigmoid(m(chunk)) for m in self.members]).mean(0)

    def completion_probabilities(self, obs: Any) -> np.ndarray:
        """The ensemble mean of p(subtask i completed | s), ``(*batch, obs_dim)`` -> ``(*batch, n_subtasks)``."""
        return self._map_chunks(self._states(obs), self._mean_probabilities).cpu().numpy()

    def stages(self, obs: Any) -> np.ndarray:
        """Predicted leading subtasks completed (mean probability > 0.5, prefix rule), ``(*batch)`` int64."""
        return prefix_stages(th.as_tensor(self.completion_probabilities(obs) > 0.5)).numpy()

    def transition_rewards(self, obs: Any, skills: Any, next_obs: Any) -> np.ndarray:
        """The sparse reward ``max(0, stage(s') - stage(s))`` (the skill is not used)."""
        gained = self.stages(next_obs) - self.stages(obs)
        return np.maximum(gained, 0).astype(np.float32)

    # ------------------------------------------------------------------ learning

    def train(
        self,
        labels: SubtaskLabels,
        max_epochs: int = 200,
        batch_size: int = 128,
        target_accuracy: float = 0.97,
        rng: np.random.Generator | None = None,
    ) -> TrainResult:
        """Fit the ensemble to all labelled states, as :meth:`RewardEnsemble.train` does to pairs.

        The loss is the binary cross-entropy of each subtask's output, each state weighted so every
        true stage weighs the same; training stops after the first epoch whose balanced stage
        accuracy (share of states whose predicted stage is right, averaged over the true stages and
        the members) exceeds ``target_accuracy``, or after ``max_epochs``. ``batch_size`` counts states.
        """
        self._check_labels(labels, SubtaskLabels, ("obs_dim", "n_subtasks"))
        arrays = labels.arrays()
        data = {
            "obs": th.as_tensor(arrays["obs"], device=self.device),
            "stages": th.as_tensor(arrays["stages"], device=self.device),
            "targets": th.as_tensor(completion_targets(arrays["stages"], self.n_subtasks), device=self.device),
            "weights": th.as_tensor(stage_weights(arrays["stages"]) if len(labels) else np.zeros(0), device=self.device),
        }
        return self._fit(
            len(labels),
            max_epochs,
            batch_size,
            target_accuracy,
            rng,
            lambda member, rows: self._member_loss(data, member, rows),
            float(self.n_members),
        )

    @staticmethod
    def _member_loss(data: dict[str, th.Tensor], member: nn.Module, rows: th.Tensor) -> tuple[th.Tensor, float]:
        """One member's stage-balanced loss on states ``rows`` and the weight of those it stages right."""
        logits = member(data["obs"][rows])
        weights = data["weights"][rows]
        per_state = F.binary_cross_entropy_with_logits(logits, data["targets"][rows], reduction="none").mean(-1)
        with th.no_grad():
            correct = float(weights[prefix_stages(logits > 0) == data["stages"][rows]].sum())
        # The weights sum to 1 over the set: n x weight has mean 1, so the loss keeps its usual scale.
        return (per_state * weights * len(data["stages"])).mean(), correct

    def accuracy(self, labels: SubtaskLabels) -> float:
        """Balanced stage accuracy of the ensemble's predicted stages on ``labels`` (NaN when empty)."""
        arrays = labels.arrays()
        if not len(labels):
            return float("nan")
        right = self.stages(arrays["obs"]) == arrays["stages"]
        return float((stage_weights(arrays["stages"]) * right).sum())
