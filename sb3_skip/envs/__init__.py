"""Kitchen task envs (FrankaKitchen-v1 with SkiP's ordered subtasks)."""

from sb3_skip.envs.episode import SOURCES, EpisodeRecord
from sb3_skip.envs.kitchen import (
    ACTION_DIM,
    OBS_DIM,
    SUBTASKS,
    TASKS,
    KitchenTask,
    KitchenTaskEnv,
    is_subtask_done,
    make_kitchen_task,
    ordered_progress,
    subtasks_done,
    validate_subtasks,
)
from sb3_skip.envs.registration import GENERIC_ENV_ID, register_kitchen_tasks

__all__ = [
    "ACTION_DIM",
    "SOURCES",
    "EpisodeRecord",
    "GENERIC_ENV_ID",
    "OBS_DIM",
    "SUBTASKS",
    "TASKS",
    "KitchenTask",
    "KitchenTaskEnv",
    "is_subtask_done",
    "make_kitchen_task",
    "ordered_progress",
    "register_kitchen_tasks",
    "subtasks_done",
    "validate_subtasks",
]
