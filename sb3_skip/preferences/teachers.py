"""Teachers that answer preference queries over pairs of segments: scripted (with B-Pref noise) or human.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021, section 4: the simulated human prefers the
segment that made more progress toward the state where the task is completed. Lee et al., "B-Pref",
NeurIPS 2021 Datasets and Benchmarks: the noise models of a simulated teacher (skip, equal, myopic,
Boltzmann-rational, mistake). Lee, Smith, Abbeel, "PEBBLE", ICML 2021: the framework around them.

Every teacher answers ``answer(seg0, seg1)`` with 1 (segment 1 preferred), 0 (segment 0),
0.5 (equally good) or None (skipped, or for a human: not answered yet), and a batch of selected
queries through ``answer_batch``, the project's teacher protocol (:mod:`sb3_skip.feedback.teacher`).

The scripted teacher's rules (docs/design.md section 8), compared in this order:

1. the true task reward earned in the segment (the larger sum wins);
2. the number of leading (ordered) subtasks of the task completed at the segment's last state;
3. progress toward the goal of the next unfinished subtask,
   ``||s_first - goal|| - ||s_last - goal||`` on that subtask's state entries, with the segment's
   FIRST and LAST states (the released code used the last state twice, so its rule 3 was always 0).
   The states are the simulator's noise-free joint positions, which segments recorded in a skill
   env carry (``Segment.qpos``); the observations are used only for segments without them. Progress
   differences below ``progress_tolerance`` are a tie: with exact comparison, objects that nobody
   touched would decide between two segments (their joints settle a little after the start state,
   and the observations add noise on top), so on the kettle tasks, where most early segments are
   idle, most labels would be coin flips that the reward model learns (docs/design.md section 8).
4. optionally (``approach_tolerance`` set; SkiP's teacher stops at rule 3): the gripper's approach
   to the next unfinished subtask's handle, ``||h_first|| - ||h_last||`` with ``h`` the vector from
   the gripper to the handle, read by forward kinematics from ``Segment.qpos``. A person watching
   two clips in which nothing was touched still prefers the arm that reached for the next object;
   rule 3 calls those pairs equal, and on the compositional tasks most pairs are of that kind (the
   arm travels to the next object before it moves it), so the learned reward is flat exactly where
   the agent must find the next subtask (docs/design.md section 8).

B-Pref's noise models need one number per segment, a "return". The scripted teacher's return is the
sum over the segment's transitions of ``reward_weight * r_t + p_t``, plus ``stage_weight * stage``
on the last transition, where ``p_t`` is transition t's progress toward the next unfinished
subtask's goal (these sum to rule 3's progress), plus, with rule 4 on, the gripper's approach to the
handle in transition t. With the default weights (stage_weight 10,
reward_weight 10 x (subtasks + 1)) the return orders segments exactly as the rules do whenever
|progress| < 5 (kitchen joint distances are a few units at most). The noise models are applied in
B-Pref's order: skip when both returns are below ``eps_skip x`` the typical segment return (by
default the running mean of |return| over the segments the teacher has seen), mark "equal" when
the returns differ by less than ``eps_equal x`` that, weight transition t by ``gamma^(M-1-t)``
(myopic: the end counts most), choose with ``softmax(beta x return)`` when ``beta > 0`` (else
by the rules on the weighted quantities), flip with probability ``eps_mistake``, and finally let
"equal" override the label with 0.5.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_skip.envs.kinematics import KitchenKinematics
from sb3_skip.envs.kitchen import SUBTASK_GOALS, SUBTASK_QPOS_INDICES, TASKS, validate_subtasks
from sb3_skip.feedback.segment import Segment
from sb3_skip.feedback.teacher import Teacher
from sb3_skip.preferences.query import Query

if TYPE_CHECKING:
    from sb3_skip.feedback.preference_store import PreferenceStore

#: Object joint i of the simulator's qpos (9..29) is entry i + 9 of the 59-dim kitchen observation.
KITCHEN_OBS_QPOS_OFFSET = 9

#: The named simulated teachers (B-Pref's presets) and their noise settings.
TEACHER_PRESETS: dict[str, dict[str, float]] = {
    "oracle": {},
    "scripted": {},
    "mistake": {"eps_mistake": 0.1},
    "noisy": {"beta": 1.0},
    "skip": {"eps_skip": 0.1},
    "myopic": {"gamma": 0.9},
    "equal": {"eps_equal": 0.1},
}
#: Every name :func:`make_teacher` accepts.
TEACHER_NAMES: tuple[str, ...] = (*TEACHER_PRESETS, "human")


def subtask_obs_indices(subtask: str) -> np.ndarray:
    """Entries of the kitchen observation that hold a subtask's joints."""
    return np.asarray(SUBTASK_QPOS_INDICES[subtask]) + KITCHEN_OBS_QPOS_OFFSET


@dataclass
class LateAnswer:
    """An answer that arrived after its query was asked (a human's).

    :param query_id: the query's id in the preference store
    :param seg0: first segment
    :param seg1: second segment
    :param label: 0, 0.5 or 1; None when the annotator skipped the query
    """

    query_id: int
    seg0: Segment
    seg1: Segment
    label: float | None


class PreferenceTeacher(Teacher[Query, float]):
    """Answers preference queries over segment pairs (the :class:`~sb3_skip.feedback.teacher.Teacher` protocol).

    Subclasses implement :meth:`answer` for one pair; :meth:`answer_batch` asks it for each query in
    turn. ``asynchronous`` teachers answer later, through :meth:`collect` (a list of :class:`LateAnswer`),
    and post their own queries to the store (the callback records only the others' answers).
    """

    @abstractmethod
    def answer(self, seg0: Segment, seg1: Segment, priority: float = 0.0) -> float | None:
        """1 if ``seg1`` is preferred, 0 if ``seg0``, 0.5 if equal, None if skipped (or not answered yet).

        :param seg0: first segment
        :param seg1: second segment
        :param priority: how informative the query is (the query selection score); teachers that
            answer later may use it to order their work
        """

    def answer_batch(self, queries: Sequence[Query]) -> list[float | None]:
        """:meth:`answer` each query, in order, with its selection score as the priority."""
        return [self.answer(query.seg0, query.seg1, priority=query.score) for query in queries]


class ScriptedPreferenceTeacher(PreferenceTeacher):
    """SkiP's scripted teacher for a kitchen task, with B-Pref's noise models (module docstring).

    :param task_subtasks: the task's ordered subtasks (or a task code such as ``"mk"``)
    :param seed: randomness of the noise models
    :param eps_skip: skip threshold, as a share of the typical segment return (0: never skip)
    :param eps_equal: "equal" threshold, as a share of the typical segment return (0: never)
    :param gamma: myopic discount, transition t of M weighted ``gamma^(M-1-t)`` (1: none)
    :param beta: Boltzmann rationality; 0 chooses deterministically by the rules
    :param eps_mistake: probability of flipping a decisive answer
    :param stage_weight: weight of the completed-subtask count in the return
    :param reward_weight: weight of the task reward in the return; default ``stage_weight * (subtasks + 1)``
    :param return_scale: fixed typical segment return for the thresholds; default the running mean
        of |return| over every segment the teacher has seen
    :param progress_tolerance: rule 3 calls two segments equal when their progress differs by less
        than this (joint units: metres or radians). 0.01 is 1 cm of the kettle's travel or 0.01 rad
        of a hinge: small against a subtask (the microwave opens 0.75 rad, the kettle moves about
        0.5 m, completion is within 0.3 of the goal) and five times the settling of an untouched
        object over five skills (up to 2e-3)
    :param approach_tolerance: None (SkiP's teacher) or rule 4's tie threshold in metres: when rules 1-3
        tie, the segment whose gripper ended nearer the next subtask's handle, by more than this than
        it started, wins (e.g. 0.02: 2 cm, against 0.3-0.8 m from the start posture to a handle)
    :param name: annotator name
    """

    def __init__(
        self,
        task_subtasks: Sequence[str] | str,
        seed: int = 0,
        eps_skip: float = 0.0,
        eps_equal: float = 0.0,
        gamma: float = 1.0,
        beta: float = 0.0,
        eps_mistake: float = 0.0,
        stage_weight: float = 10.0,
        reward_weight: float | None = None,
        return_scale: float | None = None,
        progress_tolerance: float = 0.01,
        approach_tolerance: float | None = None,
        name: str = "scripted",
    ):
        if isinstance(task_subtasks, str) and task_subtasks in TASKS:
            task_subtasks = TASKS[task_subtasks].subtasks
        self.subtasks = validate_subtasks(task_subtasks)
        for label, value in (("eps_skip", eps_skip), ("eps_equal", eps_equal), ("eps_mistake", eps_mistake)):
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{label} must be in [0, 1], got {value}.")
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"The myopic gamma must be in (0, 1], got {gamma}.")
        if beta < 0:
            raise ValueError(f"The rationality beta must be >= 0, got {beta}.")
        if return_scale is not None and return_scale < 0:
            raise ValueError(f"return_scale must be >= 0, got {return_scale}.")
        if progress_tolerance < 0:
            raise ValueError(f"progress_tolerance must be >= 0, got {progress_tolerance}.")
        if approach_tolerance is not None and not approach_tolerance >= 0:
            raise ValueError(f"approach_tolerance must be None (no approach rule) or >= 0 metres, got {approach_tolerance}.")
        self.progress_tolerance = float(progress_tolerance)
        self.approach_tolerance = None if approach_tolerance is None else float(approach_tolerance)
        self._kinematics: KitchenKinematics | None = None
        self.eps_skip, self.eps_equal, self.eps_mistake = float(eps_skip), float(eps_equal), float(eps_mistake)
        self.gamma, self.beta = float(gamma), float(beta)
        self.stage_weight = float(stage_weight)
        self.reward_weight = float(reward_weight) if reward_weight is not None else self.stage_weight * (len(self.subtasks) + 1)
        self.return_scale = return_scale
        self.name = name
        self.rng = np.random.default_rng(seed)
        self._abs_return_sum = 0.0
        self._returns_seen = 0
        self._min_obs_dim = max(int(subtask_obs_indices(s).max()) for s in self.subtasks) + 1

    # ------------------------------------------------------------------ the rules

    def _check(self, segment: Segment) -> None:
        if segment.obs.shape[1] < self._min_obs_dim:
            raise ValueError(
                f"The scripted kitchen teacher needs the 59-dim kitchen state, got states of size {segment.obs.shape[1]}."
            )

    def next_subtask(self, segment: Segment) -> str | None:
        """The first subtask not completed at the segment's last state (None when all are done)."""
        stage = segment.last_stage
        return self.subtasks[stage] if stage < len(self.subtasks) else None

    def goal_distances(self, segment: Segment) -> np.ndarray:
        """Distance of the next unfinished subtask's joints from its goal at each skill boundary (M + 1).

        Read from the noise-free simulator state when the segment has it, else from the observations.
        """
        subtask = self.next_subtask(segment)
        if subtask is None:
            return np.zeros(segment.length + 1)
        if segment.qpos is not None:
            values = np.asarray(segment.qpos, dtype=np.float64)[:, SUBTASK_QPOS_INDICES[subtask]]
        else:
            values = segment.boundary_obs[:, subtask_obs_indices(subtask)].astype(np.float64)
        return np.linalg.norm(values - SUBTASK_GOALS[subtask], axis=1)

    def progress(self, segment: Segment) -> float:
        """Rule 3: ``||s_first - goal|| - ||s_last - goal||`` for the next unfinished subtask."""
        self._check(segment)
        distances = self.goal_distances(segment)
        return float(distances[0] - distances[-1])

    def transition_progress(self, segment: Segment) -> np.ndarray:
        """Progress of each transition toward that goal (they sum to :meth:`progress`)."""
        distances = self.goal_distances(segment)
        return distances[:-1] - distances[1:]

    def handle_distances(self, segment: Segment) -> np.ndarray:
        """Gripper-to-handle distance of the next unfinished subtask at each skill boundary (M + 1), metres."""
        subtask = self.next_subtask(segment)
        if subtask is None:
            return np.zeros(segment.length + 1)
        if segment.qpos is None:
            raise ValueError(
                "The teacher's approach rule needs the simulator's joint positions of each segment (Segment.qpos), "
                "which segments recorded in a skill env carry; set approach_tolerance to None for segments without them."
            )
        if self._kinematics is None:
            self._kinematics = KitchenKinematics()
        return self._kinematics.handle_distances(segment.qpos, subtask)

    def approach(self, segment: Segment) -> float:
        """Rule 4: how much nearer the next subtask's handle the gripper ended than it started (metres)."""
        distances = self.handle_distances(segment)
        return float(distances[0] - distances[-1])

    def transition_approach(self, segment: Segment) -> np.ndarray:
        """The gripper's approach to that handle in each transition (they sum to :meth:`approach`)."""
        distances = self.handle_distances(segment)
        return distances[:-1] - distances[1:]

    def _weights(self, length: int) -> np.ndarray:
        return self.gamma ** np.arange(length - 1, -1, -1, dtype=np.float64)

    def segment_return(self, segment: Segment, weights: np.ndarray | None = None) -> float:
        """The teacher's scalar return of a segment (module docstring), optionally myopically weighted."""
        self._check(segment)
        weights = np.ones(segment.length) if weights is None else weights
        per_step = self.reward_weight * segment.true_rewards + self.transition_progress(segment)
        if self.approach_tolerance is not None:
            per_step = per_step + self.transition_approach(segment)
        return float((weights * per_step).sum() + self.stage_weight * segment.last_stage)

    def rational_label(self, seg0: Segment, seg1: Segment, weights: np.ndarray | None = None) -> float:
        """The rules, lexicographically: task reward, stage at the last state, progress, then (if on) approach.

        Returns 0.5 when the two segments tie on every rule (progress within ``progress_tolerance``,
        approach within ``approach_tolerance``).
        """
        weights = np.ones(seg0.length) if weights is None else weights
        myopic = bool(np.any(weights != 1.0))
        keys = []
        for segment in (seg0, seg1):
            self._check(segment)
            # Without weighting, rule 3 is exactly ||s_first - goal|| - ||s_last - goal||.
            progress = float((weights * self.transition_progress(segment)).sum()) if myopic else self.progress(segment)
            key = (float((weights * segment.true_rewards).sum()), segment.last_stage, progress)
            if self.approach_tolerance is not None:
                approach = float((weights * self.transition_approach(segment)).sum()) if myopic else self.approach(segment)
                key = (*key, approach)
            keys.append(key)
        tolerances = (0.0, 0.0, self.progress_tolerance, self.approach_tolerance)[: len(keys[0])]
        for value0, value1, tolerance in zip(*keys, tolerances):
            if abs(value1 - value0) > tolerance:
                return 1.0 if value1 > value0 else 0.0
        return 0.5

    # ------------------------------------------------------------------ answering

    def typical_return(self) -> float:
        """The scale of the skip and equal thresholds."""
        if self.return_scale is not None:
            return float(self.return_scale)
        return self._abs_return_sum / self._returns_seen if self._returns_seen else 0.0

    def answer(self, seg0: Segment, seg1: Segment, priority: float = 0.0) -> float | None:
        if seg0.length != seg1.length:
            raise ValueError(f"Both segments of a query need the same length, got {seg0.length} and {seg1.length}.")
        returns = (self.segment_return(seg0), self.segment_return(seg1))
        self._abs_return_sum += abs(returns[0]) + abs(returns[1])
        self._returns_seen += 2
        typical = self.typical_return()
        if self.eps_skip > 0 and max(returns) < self.eps_skip * typical:
            return None
        equal = self.eps_equal > 0 and abs(returns[1] - returns[0]) < self.eps_equal * typical
        weights = self._weights(seg0.length)
        if self.beta > 0:
            difference = self.segment_return(seg1, weights) - self.segment_return(seg0, weights)
            p_seg1 = 1.0 / (1.0 + math.exp(-max(-700.0, min(700.0, self.beta * difference))))
            label = 1.0 if self.rng.random() < p_seg1 else 0.0
        else:
            label = self.rational_label(seg0, seg1, weights)
        if self.eps_mistake > 0 and label != 0.5 and self.rng.random() < self.eps_mistake:
            label = 1.0 - label
        return 0.5 if equal else label

    def __getstate__(self) -> dict[str, Any]:
        # The kinematics' MuJoCo data is rebuilt on demand, not pickled.
        return {**self.__dict__, "_kinematics": None}

    def state_dict(self) -> dict[str, Any]:
        return {"rng": self.rng.bit_generator.state, "abs_return_sum": self._abs_return_sum, "returns_seen": self._returns_seen}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if "rng" in state:
            self.rng.bit_generator.state = state["rng"]
        self._abs_return_sum = float(state.get("abs_return_sum", 0.0))
        self._returns_seen = int(state.get("returns_seen", 0))


class HumanTeacher(PreferenceTeacher):
    """A person, through the preference store: queries are posted there, answers are read back.

    :meth:`answer` posts the query and returns at once: the label if this pair was answered before,
    else None. Answers given later (in the labelling app) come back through :meth:`collect`. It never
    waits, so training goes on while nobody answers.

    :param store: the preference store shared with the labelling app
    :param run: the run the queries belong to
    :param task: the task shown to the annotator (e.g. the env id)
    """

    asynchronous = True

    def __init__(self, store: PreferenceStore, run: str, task: str, name: str = "human"):
        self.store, self.run, self.task, self.name = store, run, task, name
        self.consumed: set[int] = set()

    def answer(self, seg0: Segment, seg1: Segment, priority: float = 0.0) -> float | None:
        query_id = self.store.post(self.run, self.task, seg0, seg1, priority=priority)
        stored = self.store.get_answer(query_id)
        if stored is None or query_id in self.consumed:
            return None
        self.consumed.add(query_id)
        return stored.label

    def collect(self) -> list[LateAnswer]:
        answers = []
        for query in self.store.answered_queries(self.run, exclude=self.consumed):
            self.consumed.add(query.id)
            answers.append(LateAnswer(query.id, query.seg0, query.seg1, query.label))
        return answers

    def state_dict(self) -> dict[str, Any]:
        return {"consumed": sorted(self.consumed)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.consumed = set(int(i) for i in state.get("consumed", ()))


def make_teacher(
    name: str,
    task_subtasks: Sequence[str] | str,
    seed: int = 0,
    store: PreferenceStore | None = None,
    run: str = "default",
    task: str | None = None,
    **overrides: Any,
) -> PreferenceTeacher:
    """A teacher by name: one of :data:`TEACHER_PRESETS` (scripted, with noise) or ``"human"``.

    :param name: teacher name, see :data:`TEACHER_NAMES`
    :param task_subtasks: the task's ordered subtasks or task code
    :param seed: randomness of the noise models
    :param store: the preference store (needed by ``"human"``)
    :param run: run name of the human teacher's queries
    :param task: task shown to a human (default: the subtasks joined with ", ")
    :param overrides: further :class:`ScriptedPreferenceTeacher` arguments (e.g. ``eps_mistake=0.2``)
    """
    if name == "human":
        if store is None:
            raise ValueError("The human teacher needs a preference store (store=PreferenceStore(path)).")
        if overrides:
            raise ValueError(f"The human teacher takes no noise settings, got {sorted(overrides)}.")
        if task is None:
            subtasks = (
                TASKS[task_subtasks].subtasks if isinstance(task_subtasks, str) and task_subtasks in TASKS else task_subtasks
            )
            task = ", ".join(validate_subtasks(subtasks))
        return HumanTeacher(store, run=run, task=task)
    if name not in TEACHER_PRESETS:
        raise ValueError(f"Unknown teacher {name!r}; valid teachers are {list(TEACHER_NAMES)}.")
    return ScriptedPreferenceTeacher(task_subtasks, seed=seed, name=name, **{**TEACHER_PRESETS[name], **overrides})
