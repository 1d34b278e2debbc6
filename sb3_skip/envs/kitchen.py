"""SkiP's evaluation tasks on FrankaKitchen-v1: ordered subtasks with D4RL's prefix rule.

FrankaKitchen-v1 (gymnasium-robotics) counts subtasks in any order and returns a nested ``Dict``
observation. SkiP (and D4RL / SPiRL before it) counts a subtask only once every earlier subtask of
the task is done, rewards 1 per newly completed subtask and acts on the flat 59-dim state. This
module provides that task env and the completion rule shared by every later phase (experts,
dataset recording, teachers).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


def _silence_adroit_notice() -> None:
    """Drop gymnasium-robotics' import-time notice about the Adroit envs' rewards, and only it.

    It is printed (not warned) on every import and concerns envs this project never uses; any
    other notice of the installed version is still printed.
    """
    try:
        import farama_notifications
    except ImportError:
        return
    notices = farama_notifications.notifications.get("gymnasium_robotics", {})
    adroit = getattr(farama_notifications, "GYMNASIUM_ROBOTICS_ADROIT_WARNING", None)
    for version in [v for v, message in notices.items() if message == adroit]:
        del notices[version]


_silence_adroit_notice()

from gymnasium_robotics.envs.franka_kitchen.kitchen_env import (  # noqa: E402
    BONUS_THRESH,
    OBS_ELEMENT_GOALS,
    OBS_ELEMENT_INDICES,
    KitchenEnv,
)

#: The seven kitchen subtasks, in the names FrankaKitchen-v1 uses.
SUBTASKS: tuple[str, ...] = (
    "microwave",
    "kettle",
    "bottom burner",
    "top burner",
    "light switch",
    "slide cabinet",
    "hinge cabinet",
)
#: Indices into the simulator's ``qpos`` (30) that decide each subtask.
SUBTASK_QPOS_INDICES: dict[str, np.ndarray] = {name: np.asarray(OBS_ELEMENT_INDICES[name]) for name in SUBTASKS}
#: Goal joint values of each subtask.
SUBTASK_GOALS: dict[str, np.ndarray] = {name: np.asarray(OBS_ELEMENT_GOALS[name], dtype=np.float64) for name in SUBTASKS}
#: A subtask is complete when its joints are within this L2 distance of the goal (noise-free qpos).
COMPLETION_THRESHOLD: float = float(BONUS_THRESH)
#: Size of the flat observation: robot qpos (9), robot qvel (9), object qpos (21), object qvel (20).
OBS_DIM = 59
#: Observation entries that are joint positions (robot 0-8, objects 18-38): the observation without
#: its velocities, the same content as D4RL's kitchen state that SPiRL and SkiP decoded from.
POSITION_OBS_INDICES: tuple[int, ...] = (*range(0, 9), *range(18, 39))
#: Size of the action: 7 joint velocities and 2 finger velocities, in [-1, 1].
ACTION_DIM = 9
#: Simulator sizes.
NQ, NV = 30, 29


@dataclass(frozen=True)
class KitchenTask:
    """One of SkiP's evaluation tasks.

    :param code: short name used in the paper's figures (``"mk"``)
    :param env_id: Gymnasium id registered when ``sb3_skip`` is imported
    :param subtasks: ordered subtasks
    :param horizon: episode length in env steps
    """

    code: str
    env_id: str
    subtasks: tuple[str, ...]
    horizon: int


#: SkiP's six tasks (docs/design.md section 1, kitchen tasks).
TASKS: dict[str, KitchenTask] = {
    task.code: task
    for task in (
        KitchenTask("m", "KitchenMicrowave-v0", ("microwave",), 100),
        KitchenTask("k", "KitchenKettle-v0", ("kettle",), 100),
        KitchenTask("mk", "KitchenMicrowaveKettle-v0", ("microwave", "kettle"), 200),
        KitchenTask("kb", "KitchenKettleBottomBurner-v0", ("kettle", "bottom burner"), 200),
        KitchenTask("mkb", "KitchenMicrowaveKettleBottomBurner-v0", ("microwave", "kettle", "bottom burner"), 280),
        KitchenTask("kbc", "KitchenKettleBottomBurnerSlideCabinet-v0", ("kettle", "bottom burner", "slide cabinet"), 280),
    )
}


def validate_subtasks(subtasks: Iterable[str]) -> tuple[str, ...]:
    """Check an ordered list of subtask names.

    :param subtasks: subtask names, e.g. ``["microwave", "kettle"]``
    :return: the names as a tuple
    :raises ValueError: on an unknown name, a repeated name or an empty list
    """
    if isinstance(subtasks, str):
        subtasks = [subtasks]
    names = tuple(subtasks)
    if not names:
        raise ValueError(f"A kitchen task needs at least one subtask; valid subtasks are {list(SUBTASKS)}.")
    unknown = [name for name in names if name not in SUBTASKS]
    if unknown:
        raise ValueError(f"Unknown kitchen subtask(s) {unknown}; valid subtasks are {list(SUBTASKS)}.")
    if len(set(names)) != len(names):
        raise ValueError(f"Each subtask may appear once in a task, got {list(names)}.")
    return names


def subtask_distance(qpos: np.ndarray, subtask: str) -> float:
    """L2 distance of a subtask's joints from their goal (the completion test uses it).

    :param qpos: simulator joint positions (30,)
    :param subtask: subtask name
    """
    return float(np.linalg.norm(qpos[SUBTASK_QPOS_INDICES[subtask]] - SUBTASK_GOALS[subtask]))


def is_subtask_done(qpos: np.ndarray, subtask: str) -> bool:
    """Whether a subtask's joints are within the completion threshold of its goal.

    :param qpos: simulator joint positions (30,)
    :param subtask: subtask name
    """
    return subtask_distance(qpos, subtask) < COMPLETION_THRESHOLD


def subtasks_done(qpos: np.ndarray, subtasks: Sequence[str] = SUBTASKS) -> list[str]:
    """The subtasks whose goal state holds in ``qpos``, in any order.

    :param qpos: simulator joint positions (30,)
    :param subtasks: which subtasks to test
    """
    return [name for name in subtasks if is_subtask_done(qpos, name)]


def ordered_progress(qpos: np.ndarray, subtasks: Sequence[str], start: int = 0) -> int:
    """Apply D4RL's prefix rule: how many leading subtasks count as done.

    Subtasks ``[0, start)`` are taken as already done; from ``start`` on, a subtask counts only if
    its goal state holds and every earlier one counted.

    :param qpos: simulator joint positions (30,)
    :param subtasks: the ordered subtasks of the task
    :param start: number of subtasks already completed earlier in the episode
    """
    done = start
    while done < len(subtasks) and is_subtask_done(qpos, subtasks[done]):
        done += 1
    return done


class KitchenTaskEnv(gym.Wrapper):
    """A SkiP kitchen task: ordered subtasks, reward 1 per newly completed one, flat 59-dim state.

    The episode terminates when every subtask is done; the horizon is a ``TimeLimit`` outside this
    wrapper (``gym.make`` of a registered id adds it). ``info`` carries, at every step (so also at
    the end of an episode), ``subtasks_completed`` (how many ordered subtasks are done),
    ``is_success`` (all of them) and ``step_completions`` (the names completed by this step).

    ``reset(options={"qpos": ..., "qvel": ...})`` starts from a given simulator state instead of the
    fixed kitchen start (subtasks already in their goal state there count as done only if they form
    a prefix of the task, and earn no reward).

    :param subtasks: ordered subtask names (see :data:`SUBTASKS`)
    :param robot_noise_ratio: FrankaKitchen-v1's robot observation noise scale
    :param object_noise_ratio: FrankaKitchen-v1's object observation noise scale
    :param render_mode: ``None`` or ``"rgb_array"`` (headless: set ``MUJOCO_GL=egl``)
    :param kitchen_kwargs: further keyword arguments for FrankaKitchen-v1 (``width``, ``height``, ...)
    """

    def __init__(
        self,
        subtasks: Sequence[str] = ("microwave",),
        robot_noise_ratio: float = 0.01,
        object_noise_ratio: float = 0.0005,
        render_mode: str | None = None,
        **kitchen_kwargs: Any,
    ):
        self.subtasks = validate_subtasks(subtasks)
        kitchen = KitchenEnv(
            tasks_to_complete=list(self.subtasks),
            terminate_on_tasks_completed=False,
            remove_task_when_completed=False,
            object_noise_ratio=object_noise_ratio,
            robot_noise_ratio=robot_noise_ratio,
            render_mode=render_mode,
            **kitchen_kwargs,
        )
        super().__init__(kitchen)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float64)
        self.action_space = kitchen.action_space
        self._num_done = 0

    @property
    def qpos(self) -> np.ndarray:
        """The simulator's noise-free joint positions (a view, copy before storing)."""
        return self.env.unwrapped.data.qpos

    @property
    def qvel(self) -> np.ndarray:
        """The simulator's noise-free joint velocities (a view, copy before storing)."""
        return self.env.unwrapped.data.qvel

    def _info(self, step_completions: list[str]) -> dict[str, Any]:
        return {
            "subtasks_completed": self._num_done,
            "is_success": self._num_done == len(self.subtasks),
            "step_completions": step_completions,
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, _ = self.env.reset(seed=seed)
        if options and ("qpos" in options or "qvel" in options):
            obs = self._set_sim_state(options.get("qpos"), options.get("qvel"))
        self._num_done = ordered_progress(self.qpos, self.subtasks)
        return obs["observation"].copy(), self._info([])

    def _set_sim_state(self, qpos: np.ndarray | None, qvel: np.ndarray | None) -> dict[str, Any]:
        kitchen = self.env.unwrapped
        qpos = kitchen.data.qpos.copy() if qpos is None else np.asarray(qpos, dtype=np.float64)
        qvel = np.zeros(NV) if qvel is None else np.asarray(qvel, dtype=np.float64)
        if qpos.shape != (NQ,) or qvel.shape != (NV,):
            raise ValueError(
                f"reset options need qpos of shape ({NQ},) and qvel of shape ({NV},), got {qpos.shape} and {qvel.shape}."
            )
        kitchen.robot_env.set_state(qpos, qvel)
        # Recompute the observation; this also refreshes the robot's last observed qpos, which the
        # velocity controller integrates from.
        return kitchen._get_obs(kitchen.robot_env._get_obs())

    def step(self, action):
        obs, _, _, truncated, _ = self.env.step(action)
        before = self._num_done
        self._num_done = ordered_progress(self.qpos, self.subtasks, start=before)
        reward = float(self._num_done - before)
        terminated = self._num_done == len(self.subtasks)
        return obs["observation"].copy(), reward, terminated, truncated, self._info(list(self.subtasks[before : self._num_done]))


def make_kitchen_task(
    subtasks: Sequence[str] | str,
    max_episode_steps: int | None = None,
    **kwargs: Any,
) -> gym.Env:
    """Build a kitchen task env from a task code (``"mkb"``) or any ordered list of subtasks.

    :param subtasks: a code of :data:`TASKS` or a list of subtask names
    :param max_episode_steps: horizon; defaults to the task's (or 280 for a custom list)
    :param kwargs: passed to :class:`KitchenTaskEnv`
    :return: the task env inside a ``TimeLimit``
    """
    if isinstance(subtasks, str) and subtasks in TASKS:
        task = TASKS[subtasks]
        subtasks, default_horizon = task.subtasks, task.horizon
    else:
        default_horizon = 280
    env = KitchenTaskEnv(subtasks=subtasks, **kwargs)
    return gym.wrappers.TimeLimit(env, max_episode_steps or default_horizon)
