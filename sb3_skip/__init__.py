"""sb3-skip: Skill Preferences (SkiP) on Stable-Baselines3.

Wang, Lee, Hakhamaneshi, Abbeel, Laskin. "Skill Preferences: Learning to Extract and Execute
Robotic Skills from Human Feedback." CoRL 2021.

Importing the package registers the kitchen task envs (``KitchenMicrowaveKettle-v0``, ...), so
``gym.make`` and RL Zoo's ``--gym-packages sb3_skip`` find them. The main classes are reachable
from here, imported on first use so that ``import sb3_skip`` stays light (no torch)::

    from sb3_skip import PriorSAC, SkillEnv, make_kitchen_task
"""

import os

from sb3_skip.common.lazy import lazy_getattr
from sb3_skip.envs import TASKS, register_kitchen_tasks

with open(os.path.join(os.path.dirname(__file__), "version.txt")) as _file:
    __version__ = _file.read().strip()

register_kitchen_tasks()

#: Public names imported on first access, and the module that holds each.
_LAZY = {
    "PriorSAC": "sb3_skip.algos",
    "SkillEnv": "sb3_skip.wrappers",
    "make_kitchen_task": "sb3_skip.envs",
    "KitchenTaskEnv": "sb3_skip.envs",
    "SkillCheckpoint": "sb3_skip.skills",
    "PreferenceRewardWrapper": "sb3_skip.preferences",
    "PreferenceCallback": "sb3_skip.preferences",
}

__getattr__ = lazy_getattr(__name__, _LAZY)


__all__ = ["TASKS", "__version__", *_LAZY]
