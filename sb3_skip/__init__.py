"""sb3-skip: Skill Preferences (SkiP) on Stable-Baselines3.

Wang, Lee, Hakhamaneshi, Abbeel, Laskin. "Skill Preferences: Learning to Extract and Execute
Robotic Skills from Human Feedback." CoRL 2021.

Importing the package registers the kitchen task envs (``KitchenMicrowaveKettle-v0``, ...), so
``gym.make`` and RL Zoo's ``--gym-packages sb3_skip`` find them.
"""

import os

from sb3_skip.envs import TASKS, register_kitchen_tasks

with open(os.path.join(os.path.dirname(__file__), "version.txt")) as _file:
    __version__ = _file.read().strip()

register_kitchen_tasks()

__all__ = ["TASKS", "__version__"]
