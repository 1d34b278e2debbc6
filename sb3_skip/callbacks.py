"""SB3 callbacks of the project.

Zoo configs and committed run configs name ``sb3_skip.callbacks.TaskProgressCallback``, so this
module keeps its path at the package root.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback


class TaskProgressCallback(BaseCallback):
    """Logs how far training episodes get in the kitchen task: mean ordered subtasks completed
    (``rollout/subtasks_completed``) and the share of episodes completing the task
    (``rollout/task_success``), over the last ``window`` finished episodes.

    It reads ``info["subtasks_completed"]`` / ``info["is_success"]`` of the final step, which the
    kitchen task env sets and :class:`~sb3_skip.wrappers.SkillEnv` passes through.

    :param window: number of recent episodes averaged
    :param verbose: verbosity
    """

    def __init__(self, window: int = 100, verbose: int = 0):
        super().__init__(verbose)
        self.subtasks: deque[float] = deque(maxlen=window)
        self.successes: deque[float] = deque(maxlen=window)

    def _on_step(self) -> bool:
        for done, info in zip(self.locals.get("dones", ()), self.locals.get("infos", ())):
            if done and "subtasks_completed" in info:
                self.subtasks.append(float(info["subtasks_completed"]))
                self.successes.append(float(info.get("is_success", False)))
        if self.subtasks:
            self.logger.record("rollout/subtasks_completed", float(np.mean(self.subtasks)))
            self.logger.record("rollout/task_success", float(np.mean(self.successes)))
        return True
