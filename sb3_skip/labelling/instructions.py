"""What the annotator is told: per-task instructions for preference queries and trajectory labels.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021, section 4: the (simulated) human prefers the
segment that makes more progress toward completing the task's subtasks in order; during skill
extraction, the human marks trajectories as structured (purposeful, demonstration-like) or noisy.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from sb3_skip.envs.kitchen import SUBTASKS, TASKS

#: What each kitchen subtask looks like when done.
SUBTASK_DESCRIPTIONS: dict[str, str] = {
    "microwave": "open the microwave door",
    "kettle": "move the kettle to the top-left burner",
    "bottom burner": "turn the bottom-left burner knob",
    "top burner": "turn the top-left burner knob",
    "light switch": "flip the light switch",
    "slide cabinet": "slide the upper cabinet door open",
    "hinge cabinet": "open the hinged upper cabinet door",
}

#: Shown with every trajectory (extraction) label.
TRAJECTORY_INSTRUCTIONS = (
    "Structured: the robot purposefully works on kitchen subtasks (opening doors, moving the kettle, turning "
    "knobs), as a demonstration would, even if slowly or imperfectly. Noisy: the arm mostly flails or drifts "
    "without purpose. Keys: S = structured, N = noisy."
)

_KEYS = "Keys: \u2190 / 1 = left, \u2192 / 2 = right, \u2191 / E = equal, \u2193 / C = can't tell, space = pause."


def task_subtasks(task: str) -> tuple[str, ...] | None:
    """The ordered subtasks of a task named in the store (an env id, a task code or ``"a, b"``), else None."""
    for known in TASKS.values():
        if task in (known.env_id, known.code):
            return tuple(known.subtasks)
    names = tuple(part.strip() for part in task.split(","))
    return names if names and all(name in SUBTASKS for name in names) else None


def preference_instructions(task: str) -> str:
    """What "better" means for a task's preference queries."""
    subtasks = task_subtasks(task)
    if subtasks is None:
        return f"Task: {task}. Choose the clip that makes more progress on the task. " + _KEYS
    steps = "; then ".join(SUBTASK_DESCRIPTIONS[s] for s in subtasks)
    order = " in this order" if len(subtasks) > 1 else ""
    return (
        f"Task{order}: {steps}. Prefer the clip that completes more of these subtasks{order}; if they complete "
        "the same number, the one that gets closer to completing the next one. A subtask done out of order counts "
        "for nothing. Choose equal when both are equally good (e.g. neither makes progress), can't tell when you "
        "cannot judge. " + _KEYS
    )


class Instructions:
    """Instructions by task, with optional overrides from a JSON file ``{"task": "text", ...}``.

    :param path: the JSON file of overrides (the key ``"trajectories"`` overrides the trajectory text)
    """

    def __init__(self, path: str | os.PathLike | None = None):
        self.overrides: dict[str, str] = {}
        if path is not None:
            with open(Path(path), encoding="utf-8") as f:
                data = json.load(f)
            if not isinstance(data, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
                raise ValueError(f"{path} must hold a JSON object of task name -> instruction text.")
            self.overrides = data

    def preferences(self, task: str) -> str:
        """The text shown with a preference query of ``task``."""
        return self.overrides.get(task) or preference_instructions(task)

    def trajectories(self) -> str:
        """The text shown with a trajectory label."""
        return self.overrides.get("trajectories") or TRAJECTORY_INSTRUCTIONS
