"""Register SkiP's kitchen tasks as Gymnasium ids (done when ``sb3_skip`` is imported)."""

import gymnasium as gym

from sb3_skip.envs.kitchen import TASKS

#: Generic id: ``gym.make("KitchenTask-v0", subtasks=[...], max_episode_steps=...)``.
GENERIC_ENV_ID = "KitchenTask-v0"
#: Its default horizon (env steps), as :func:`~sb3_skip.envs.kitchen.make_kitchen_task` uses for a custom list.
GENERIC_HORIZON = 280


def register_kitchen_tasks() -> None:
    """Register the six tasks (``KitchenMicrowaveKettle-v0``, ...) and ``KitchenTask-v0``; idempotent."""
    for task in TASKS.values():
        if task.env_id not in gym.registry:
            gym.register(
                id=task.env_id,
                entry_point="sb3_skip.envs.kitchen:KitchenTaskEnv",
                max_episode_steps=task.horizon,
                kwargs={"subtasks": task.subtasks},
            )
    if GENERIC_ENV_ID not in gym.registry:
        gym.register(id=GENERIC_ENV_ID, entry_point="sb3_skip.envs.kitchen:KitchenTaskEnv", max_episode_steps=GENERIC_HORIZON)
