"""A reward model learned from preferences: an ensemble of MLPs r(s, z) trained with Bradley-Terry.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021, eq. 2-3: preferences over state-skill
segments; Lee, Smith, Abbeel, "PEBBLE", ICML 2021: the ensemble, its training schedule (up to a
maximum number of epochs, stopping once the training accuracy exceeds 97%) and ensemble-based query
selection; Lee et al., "B-Pref", NeurIPS 2021 Datasets and Benchmarks: "equal" answers as a 0.5
target. The RL reward is the ensemble mean, shifted by ``reward_offset`` (below).

``P[seg1 > seg0] = exp(sum_t r(s1_t, z1_t)) / (exp(sum_t r(s0_t, z0_t)) + exp(sum_t r(s1_t, z1_t)))``,
trained with the cross-entropy to the teacher's label ``y`` (1: seg1 preferred, 0: seg0, 0.5: equal).

Why the RL reward is shifted: both segments of a query have M transitions, so preferences fix r only
up to a constant per step, and a constant is harmless while episodes end only at the time limit (SAC
bootstraps through truncation). The kitchen episode also *terminates*, when the task is done, and
then the constant decides whether finishing pays: with rewards above 0, an agent that has done all
subtasks but the last earns more by never doing it: on mk, a reward model learned without the offset
paid idle transitions after the microwave so well that the kettle's completion, which ends the
episode, never paid (docs/design.md section 7 has the numbers). The default offset, -1, the upper
bound of the members' tanh, makes every RL reward <= 0: reaching a terminal state is then worth at
least as much as staying anywhere, which is what the teacher says of a completed task. For an env
whose episodes terminate on failure (a fall), 0 or a positive offset is the right choice instead.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from torch import nn
from torch.nn import functional as F

from sb3_skip.common.atomic import atomic_torch_save, torch_load
from sb3_skip.feedback.preference_store import LABEL_VALUES, check_label  # noqa: F401  (LABEL_VALUES: part of this module's API)
from sb3_skip.preferences.semi_supervised import (
    SemiSupervision,
    UnlabelledPairs,
    crop_masks,
    pseudo_label_loss,
    segment_sums,
)

#: Rows per forward pass when predicting large batches (a replay buffer).
PREDICT_CHUNK = 65536


def hidden_layers(in_dim: int, hidden: int = 256, n_layers: int = 3) -> list[nn.Module]:
    """``n_layers`` hidden layers of ``hidden`` units with LeakyReLU (the trunk of every member)."""
    layers: list[nn.Module] = []
    width = in_dim
    for _ in range(n_layers):
        layers += [nn.Linear(width, hidden), nn.LeakyReLU()]
        width = hidden
    return layers


def reward_mlp(in_dim: int, hidden: int = 256, n_layers: int = 3) -> nn.Sequential:
    """One member: ``n_layers`` hidden layers of ``hidden`` units with LeakyReLU, tanh output."""
    return nn.Sequential(*hidden_layers(in_dim, hidden, n_layers), nn.Linear(hidden, 1), nn.Tanh())


class PreferenceLabels:
    """The reward model's training set: labelled pairs of segments of equal length.

    Each entry holds both segments' states before each skill ``(M, obs_dim)``, their skills
    ``(M, skill_dim)`` and the label (1: segment 1 preferred, 0: segment 0, 0.5: equal).

    :param obs_dim: size of a state
    :param skill_dim: size of a skill (the skill env's action)
    :param segment_length: M, skill transitions per segment
    """

    def __init__(self, obs_dim: int, skill_dim: int, segment_length: int):
        self.obs_dim, self.skill_dim, self.segment_length = int(obs_dim), int(skill_dim), int(segment_length)
        self._obs0: list[np.ndarray] = []
        self._skills0: list[np.ndarray] = []
        self._obs1: list[np.ndarray] = []
        self._skills1: list[np.ndarray] = []
        self._labels: list[float] = []

    def _check(self, name: str, array: Any, width: int) -> np.ndarray:
        array = np.asarray(array, dtype=np.float32)
        if array.shape != (self.segment_length, width):
            raise ValueError(f"{name} must have shape ({self.segment_length}, {width}), got {array.shape}.")
        return array

    def add(self, obs0: np.ndarray, skills0: np.ndarray, obs1: np.ndarray, skills1: np.ndarray, label: float) -> None:
        """Add one labelled pair (label 1: segment 1 preferred)."""
        entry = (
            self._check("obs0", obs0, self.obs_dim),
            self._check("skills0", skills0, self.skill_dim),
            self._check("obs1", obs1, self.obs_dim),
            self._check("skills1", skills1, self.skill_dim),
        )
        value = check_label(label)
        for store, array in zip((self._obs0, self._skills0, self._obs1, self._skills1), entry):
            store.append(array)
        self._labels.append(value)

    def __len__(self) -> int:
        return len(self._labels)

    def arrays(self) -> dict[str, np.ndarray]:
        """All entries stacked: ``obs0, skills0, obs1, skills1`` (N, M, .) and ``labels`` (N,)."""
        m = self.segment_length

        def stack(items: list[np.ndarray], width: int) -> np.ndarray:
            return np.stack(items) if items else np.zeros((0, m, width), dtype=np.float32)

        return {
            "obs0": stack(self._obs0, self.obs_dim),
            "skills0": stack(self._skills0, self.skill_dim),
            "obs1": stack(self._obs1, self.obs_dim),
            "skills1": stack(self._skills1, self.skill_dim),
            "labels": np.asarray(self._labels, dtype=np.float32),
        }

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to rebuild the set (for a resumable state file)."""
        return {"obs_dim": self.obs_dim, "skill_dim": self.skill_dim, "segment_length": self.segment_length, **self.arrays()}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> PreferenceLabels:
        labels = cls(state["obs_dim"], state["skill_dim"], state["segment_length"])
        for entry in zip(state["obs0"], state["skills0"], state["obs1"], state["skills1"], state["labels"]):
            labels.add(*entry)
        return labels


@dataclass
class TrainResult:
    """What one :meth:`RewardEnsemble.train` call did.

    :param epochs: epochs run
    :param accuracy: training accuracy of the last epoch on decisive (non-equal) labels, averaged
        over members; NaN when every label is "equal"
    :param loss: mean Bradley-Terry loss per member in the last epoch
    """

    epochs: int
    accuracy: float
    loss: float


class LearnedReward:
    """An ensemble of seeded MLP members with one Adam optimiser, a version and atomic files.

    The shared part of the learned rewards (:class:`RewardEnsemble` from preferences,
    :class:`~sb3_skip.preferences.subtask_classifier.SubtaskClassifier` for the sparse ablation).
    Not an ``nn.Module`` itself; the networks are in :attr:`members`. A subclass builds one member
    in :meth:`_member`, adds its own constructor arguments to :attr:`config` and rewards skill
    transitions in :meth:`transition_rewards`.

    :param n_members: ensemble size
    :param hidden: width of the hidden layers
    :param n_layers: number of hidden layers
    :param learning_rate: Adam learning rate (one optimiser over all members, as in PEBBLE)
    :param seed: seeds the initial weights (the same seed gives the same networks in every process)
    :param device: torch device
    """

    #: Constructor arguments a saved file must match to be loaded.
    shape_keys: tuple[str, ...] = ("n_members", "hidden", "n_layers")

    def __init__(
        self,
        n_members: int = 3,
        hidden: int = 256,
        n_layers: int = 3,
        learning_rate: float = 3e-4,
        seed: int = 0,
        device: str | th.device = "cpu",
    ):
        self._check_positive(n_members=n_members, hidden=hidden, n_layers=n_layers)
        if not learning_rate > 0:
            raise ValueError(f"The learning rate must be > 0, got {learning_rate}.")
        self.n_members, self.hidden, self.n_layers = int(n_members), int(hidden), int(n_layers)
        self.learning_rate, self.seed = float(learning_rate), int(seed)
        self.device = th.device(device)
        with th.random.fork_rng(devices=[]):
            th.manual_seed(self.seed)
            self.members = nn.ModuleList([self._member() for _ in range(self.n_members)]).to(self.device)
        self.optimizer = th.optim.Adam(self.members.parameters(), lr=self.learning_rate)
        #: Incremented by whoever updates the model (the preference callback), saved with it.
        self.version = 0

    def _check_positive(self, **values: int) -> None:
        for name, value in values.items():
            if int(value) < 1:
                raise ValueError(f"{type(self).__name__} needs {name} >= 1, got {value}.")

    def _member(self) -> nn.Module:
        """One freshly initialised member network."""
        raise NotImplementedError

    def transition_rewards(self, obs: Any, skills: Any, next_obs: Any) -> np.ndarray:
        """The RL reward of skill transitions ``s --z--> s'``, batch ``(*batch, dim)`` -> ``(*batch)``."""
        raise NotImplementedError

    # ------------------------------------------------------------------ configuration and files

    @property
    def config(self) -> dict[str, Any]:
        """Constructor arguments (without the device)."""
        return {
            "n_members": self.n_members,
            "hidden": self.hidden,
            "n_layers": self.n_layers,
            "learning_rate": self.learning_rate,
            "seed": self.seed,
        }

    def state_dict(self, include_optimizer: bool = True) -> dict[str, Any]:
        """Configuration, weights, version and (optionally) the optimiser state."""
        state = {"config": self.config, "members": self.members.state_dict(), "version": self.version}
        if include_optimizer:
            state["optimizer"] = self.optimizer.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Load weights (and optimiser state when present) saved by :meth:`state_dict`."""
        config = state.get("config", {})
        for key in self.shape_keys:
            if key in config and config[key] != getattr(self, key):
                raise ValueError(f"Reward model {key} mismatch: saved {config[key]}, this model {getattr(self, key)}.")
        self.members.load_state_dict(state["members"])
        if "optimizer" in state:
            self.optimizer.load_state_dict(state["optimizer"])
        self.version = int(state.get("version", 0))

    def save(self, path: str | os.PathLike, include_optimizer: bool = True) -> None:
        """Write :meth:`state_dict` atomically (readers never see a partial file)."""
        atomic_torch_save(self.state_dict(include_optimizer), path)

    @classmethod
    def load(cls, path: str | os.PathLike, device: str | th.device = "cpu") -> LearnedReward:
        """A model from a file written by :meth:`save`."""
        state = torch_load(path)
        model = cls(**cls._file_config(state["config"]), device=device)
        model.load_state_dict(state)
        return model

    @classmethod
    def _file_config(cls, config: dict[str, Any]) -> dict[str, Any]:
        """Constructor arguments of a saved file (a subclass fills in what older files lack)."""
        return dict(config)

    # ------------------------------------------------------------------ shared loops

    def _map_chunks(self, x: th.Tensor, fn: Any) -> th.Tensor:
        """``fn`` on rows of ``x`` (``(*batch, dim)``) in chunks of :data:`PREDICT_CHUNK`, without gradients."""
        flat = x.reshape(-1, x.shape[-1])
        with th.inference_mode():
            out = th.cat([fn(flat[start : start + PREDICT_CHUNK]) for start in range(0, max(1, flat.shape[0]), PREDICT_CHUNK)])
        return out.reshape((*x.shape[:-1], *out.shape[1:]))

    def _fit(
        self,
        n: int,
        max_epochs: int,
        batch_size: int,
        target_accuracy: float,
        rng: np.random.Generator | None,
        member_loss: Any,
        accuracy_total: float,
    ) -> TrainResult:
        """Epochs over ``n`` examples, each member on its own shuffle of them, early stopping on accuracy.

        ``member_loss(member, rows)`` gives one member's loss on the examples ``rows`` and its correct
        score there; an epoch's accuracy is the summed score over ``accuracy_total`` (0: undefined,
        NaN, no early stop).
        """
        if max_epochs < 1 or batch_size < 1:
            raise ValueError(f"max_epochs and batch_size must be >= 1, got {max_epochs} and {batch_size}.")
        if n == 0:
            raise ValueError("Cannot train the reward model without labels.")
        rng = rng if rng is not None else np.random.default_rng(0)
        self.members.train()
        accuracy = loss_value = float("nan")
        epoch = 0
        for epoch in range(1, max_epochs + 1):  # noqa: B007  (read after the loop: epochs run)
            orders = th.as_tensor(np.stack([rng.permutation(n) for _ in range(self.n_members)]), device=self.device)
            correct, total_loss = 0.0, 0.0
            for start in range(0, n, batch_size):
                idx = orders[:, start : start + batch_size]  # (members, b)
                loss, member_correct = self._members_step(idx, member_loss)
                total_loss += loss * idx.shape[1]
                correct += member_correct
            loss_value = total_loss / (n * self.n_members)
            accuracy = correct / accuracy_total if accuracy_total else float("nan")
            if accuracy_total and accuracy > target_accuracy:
                break
        self.members.eval()
        return TrainResult(epochs=epoch, accuracy=float(accuracy), loss=float(loss_value))

    def _check_labels(self, labels: Any, labels_type: type, sizes: tuple[str, ...]) -> None:
        """Refuse a training set of another type, or whose ``sizes`` differ from this model's."""
        if not isinstance(labels, labels_type):
            raise ValueError(f"train() needs {labels_type.__name__}, got {type(labels).__name__}.")
        theirs, ours = ({k: getattr(x, k) for k in sizes} for x in (labels, self))
        if theirs != ours:
            raise ValueError(f"Labels of {theirs} do not fit a {type(self).__name__} of {ours}.")

    def _members_step(self, idx: th.Tensor, member_loss: Any) -> tuple[float, float]:
        """One optimiser step on the summed member losses, member m on rows ``idx[m]``; returns loss and score."""
        total = th.zeros((), device=self.device)
        correct = 0.0
        for member, rows in zip(self.members, idx):
            loss, member_correct = member_loss(member, rows)
            total = total + loss
            correct += member_correct
        self.optimizer.zero_grad()
        total.backward()
        self.optimizer.step()
        return float(total.detach()), correct


class RewardEnsemble(LearnedReward):
    """An ensemble of reward networks r(s, z) learned from preferences over segments.

    Inputs are raw states and skills (the skill env's action, in [-1, 1]).

    :param obs_dim: size of a state
    :param skill_dim: size of a skill
    :param n_members: ensemble size; this and the further arguments but the last as :class:`LearnedReward`'s
    :param reward_offset: added to the ensemble mean in the RL reward (:meth:`transition_rewards`);
        the default -1 makes it <= 0, so that terminating at success pays (module docstring)
    """

    shape_keys = ("obs_dim", "skill_dim", *LearnedReward.shape_keys)

    def __init__(
        self,
        obs_dim: int,
        skill_dim: int,
        n_members: int = 3,
        hidden: int = 256,
        n_layers: int = 3,
        learning_rate: float = 3e-4,
        seed: int = 0,
        device: str | th.device = "cpu",
        reward_offset: float = -1.0,
    ):
        self._check_positive(obs_dim=obs_dim, skill_dim=skill_dim)
        if not np.isfinite(reward_offset):
            raise ValueError(f"reward_offset must be a finite number, got {reward_offset}.")
        self.obs_dim, self.skill_dim = int(obs_dim), int(skill_dim)
        self.reward_offset = float(reward_offset)
        super().__init__(n_members, hidden, n_layers, learning_rate, seed, device)

    def _member(self) -> nn.Module:
        return reward_mlp(self.obs_dim + self.skill_dim, self.hidden, self.n_layers)

    @property
    def config(self) -> dict[str, Any]:
        return {"obs_dim": self.obs_dim, "skill_dim": self.skill_dim, **super().config, "reward_offset": self.reward_offset}

    @classmethod
    def _file_config(cls, config: dict[str, Any]) -> dict[str, Any]:
        # A file without the entry was trained and used without an offset.
        return {"reward_offset": 0.0, **config}

    def transition_rewards(self, obs: Any, skills: Any, next_obs: Any = None) -> np.ndarray:
        """The RL reward: :meth:`predict` of the state before the skill and the skill, plus ``reward_offset``.

        The next state is not used.
        """
        return self.predict(obs, skills) + np.float32(self.reward_offset)

    # ------------------------------------------------------------------ predictions

    def _inputs(self, obs: Any, skills: Any) -> th.Tensor:
        obs = th.as_tensor(np.asarray(obs), dtype=th.float32, device=self.device)
        skills = th.as_tensor(np.asarray(skills), dtype=th.float32, device=self.device)
        if obs.ndim < 1 or obs.shape[-1] != self.obs_dim:
            raise ValueError(f"States must end in dimension {self.obs_dim}, got shape {tuple(obs.shape)}.")
        if skills.ndim < 1 or skills.shape[-1] != self.skill_dim:
            raise ValueError(f"Skills must end in dimension {self.skill_dim}, got shape {tuple(skills.shape)}.")
        if obs.shape[:-1] != skills.shape[:-1]:
            raise ValueError(
                f"States and skills must have the same leading shape, got {tuple(obs.shape)} and {tuple(skills.shape)}."
            )
        return th.cat([obs, skills], dim=-1)

    def member_rewards(self, obs: Any, skills: Any) -> th.Tensor:
        """Each member's reward, shape ``(n_members, *batch)`` (with gradients)."""
        x = self._inputs(obs, skills)
        return th.stack([member(x).squeeze(-1) for member in self.members])

    def predict(self, obs: Any, skills: Any) -> np.ndarray:
        """The ensemble mean of r(s, z) (what the preferences sum over), for a batch ``(*batch, dim)`` -> ``(*batch)``.

        A single state and skill give a 0-d array.
        """
        x = self._inputs(obs, skills)
        mean = self._map_chunks(x, lambda chunk: self._member_outputs(chunk).mean(0))
        return mean.cpu().numpy()

    def _member_outputs(self, x: th.Tensor) -> th.Tensor:
        """Each member's r of the rows of ``x``, ``(n_members, rows)``."""
        return th.stack([m(x).squeeze(-1) for m in self.members])

    def reward_and_disagreement(self, obs: Any, skills: Any) -> tuple[np.ndarray, np.ndarray]:
        """In one pass over the members: the RL reward (:meth:`transition_rewards`) and the ensemble's
        standard deviation of r(s, z) (RUNE's exploration bonus: :mod:`sb3_skip.preferences.exploration`),
        each ``(*batch, dim)`` -> ``(*batch)``."""
        x = self._inputs(obs, skills)

        def mean_and_std(chunk: th.Tensor) -> th.Tensor:
            outputs = self._member_outputs(chunk)
            return th.stack([outputs.mean(0), outputs.std(0, unbiased=False)], dim=-1)

        both = self._map_chunks(x, mean_and_std).cpu().numpy()
        return both[..., 0] + np.float32(self.reward_offset), both[..., 1]

    def disagreement(self, obs: Any, skills: Any) -> np.ndarray:
        """The ensemble's standard deviation of r(s, z) over members (see :meth:`reward_and_disagreement`)."""
        return self.reward_and_disagreement(obs, skills)[1]

    def _check_segments(self, obs: Any, skills: Any, name: str) -> None:
        shape = np.shape(obs)
        if len(shape) != 3:
            raise ValueError(f"{name} states must have shape (batch, segment_length, {self.obs_dim}), got {shape}.")

    def preference_logits(self, obs0: Any, skills0: Any, obs1: Any, skills1: Any) -> th.Tensor:
        """Per member, ``sum r(seg1) - sum r(seg0)``: the logit of P[seg1 > seg0], shape ``(n_members, batch)``."""
        self._check_segments(obs0, skills0, "Segment 0")
        self._check_segments(obs1, skills1, "Segment 1")
        if np.shape(obs0)[:2] != np.shape(obs1)[:2]:
            raise ValueError(
                f"Both segments of a pair need the same batch and length, got {np.shape(obs0)} and {np.shape(obs1)}."
            )
        returns0 = self.member_rewards(obs0, skills0).sum(-1)
        returns1 = self.member_rewards(obs1, skills1).sum(-1)
        return returns1 - returns0

    def preference_probabilities(self, obs0: Any, skills0: Any, obs1: Any, skills1: Any) -> np.ndarray:
        """Each member's P[seg1 > seg0] for a batch of pairs, shape ``(n_members, batch)`` (for query selection)."""
        with th.inference_mode():
            return th.sigmoid(self.preference_logits(obs0, skills0, obs1, skills1)).cpu().numpy()

    # ------------------------------------------------------------------ learning

    def loss(self, obs0: Any, skills0: Any, obs1: Any, skills1: Any, labels: Any) -> th.Tensor:
        """Bradley-Terry cross-entropy summed over members (each member's mean over the batch)."""
        logits = self.preference_logits(obs0, skills0, obs1, skills1)
        target = th.as_tensor(np.asarray(labels), dtype=th.float32, device=self.device).expand_as(logits)
        return F.binary_cross_entropy_with_logits(logits, target, reduction="none").mean(-1).sum()

    def train(
        self,
        labels: PreferenceLabels,
        max_epochs: int = 200,
        batch_size: int = 128,
        target_accuracy: float = 0.97,
        rng: np.random.Generator | None = None,
        semi: SemiSupervision | None = None,
        unlabelled: UnlabelledPairs | None = None,
    ) -> TrainResult:
        """Fit the ensemble to all labels: each member sees its own shuffle of them every epoch.

        Stops after the first epoch whose training accuracy (on decisive labels, from the epoch's
        forward passes, averaged over members) exceeds ``target_accuracy``, or after ``max_epochs``.

        :param labels: the labelled pairs
        :param max_epochs: the most epochs to run
        :param batch_size: pairs per gradient step
        :param target_accuracy: early-stopping accuracy
        :param rng: shuffling randomness (a fixed default when None)
        :param semi: SURF's pseudo-labels and temporal cropping (:mod:`sb3_skip.preferences.semi_supervised`);
            None trains on the labels alone, uncropped
        :param unlabelled: the pool the pseudo-labels are made on (needed when ``semi`` makes them)
        """
        self._check_labels(labels, PreferenceLabels, ("obs_dim", "skill_dim"))
        semi = semi or SemiSupervision()
        semi.check_segment_length(labels.segment_length)
        if semi.pseudo_labels and (unlabelled is None or not len(unlabelled)):
            raise ValueError("Pseudo-labels need a non-empty pool of unlabelled pairs (`unlabelled`).")
        rng = rng if rng is not None else np.random.default_rng(0)
        data = {k: th.as_tensor(v, device=self.device) for k, v in labels.arrays().items()}
        decisive = data["labels"] != 0.5
        pool = {k: th.as_tensor(v, device=self.device) for k, v in unlabelled.arrays().items()} if semi.pseudo_labels else None

        def masks(n: int) -> tuple[th.Tensor, th.Tensor] | None:
            if not semi.crop:
                return None
            mask0, mask1 = crop_masks(n, labels.segment_length, semi.crop, rng)
            return th.as_tensor(mask0, device=self.device), th.as_tensor(mask1, device=self.device)

        def member_loss(member: nn.Module, rows: th.Tensor) -> tuple[th.Tensor, float]:
            loss, correct = self._member_loss(data, decisive, member, rows, masks(len(rows)))
            if pool is not None:
                pooled = th.as_tensor(rng.integers(0, len(unlabelled), size=len(rows) * semi.batch_ratio), device=self.device)
                loss = loss + semi.weight * pseudo_label_loss(member, pool, pooled, semi.threshold, masks(len(pooled)))
            return loss, correct

        return self._fit(
            len(labels), max_epochs, batch_size, target_accuracy, rng, member_loss, float(decisive.sum()) * self.n_members
        )

    @staticmethod
    def _member_loss(
        data: dict[str, th.Tensor],
        decisive: th.Tensor,
        member: nn.Module,
        rows: th.Tensor,
        masks: tuple[th.Tensor, th.Tensor] | None = None,
    ) -> tuple[th.Tensor, float]:
        """One member's Bradley-Terry loss on pairs ``rows`` (summed over the crops' windows when
        ``masks`` are given) and its correct count on the decisive ones."""
        x0 = th.cat([data["obs0"][rows], data["skills0"][rows]], dim=-1)
        x1 = th.cat([data["obs1"][rows], data["skills1"][rows]], dim=-1)
        mask0, mask1 = masks if masks is not None else (None, None)
        logits = segment_sums(member(x1).squeeze(-1), mask1) - segment_sums(member(x0).squeeze(-1), mask0)
        target = data["labels"][rows]
        with th.no_grad():
            correct = float(((logits > 0).float() == target)[decisive[rows]].sum())
        return F.binary_cross_entropy_with_logits(logits, target), correct

    def accuracy(self, labels: PreferenceLabels) -> float:
        """Share of decisive labels each member predicts right, averaged over members (NaN if none)."""
        arrays = labels.arrays()
        decisive = arrays["labels"] != 0.5
        if not decisive.any():
            return float("nan")
        probs = self.preference_probabilities(arrays["obs0"], arrays["skills0"], arrays["obs1"], arrays["skills1"])
        predicted = (probs > 0.5).astype(np.float32)
        return float((predicted[:, decisive] == arrays["labels"][decisive]).mean())
