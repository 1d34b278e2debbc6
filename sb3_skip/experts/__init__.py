"""Scripted experts that complete the seven kitchen subtasks and chain them into demonstrations."""

from sb3_skip.experts.expert import (
    BLOCKED_ORDERS,
    CHAINED_SUCCESSOR_WEIGHTS,
    HELD_OUT_SEQUENCES,
    SUBTASK_ORDERINGS,
    ScriptedExpert,
    contains_sequence,
    rollout_expert,
    sample_subtask_sequence,
)
from sb3_skip.experts.ik import UNSMOOTHED_GAINS, ArmController, ControllerGains
from sb3_skip.experts.motion import ExpertStyle, MotionContext
from sb3_skip.experts.recipes import RECIPES

__all__ = [
    "BLOCKED_ORDERS",
    "CHAINED_SUCCESSOR_WEIGHTS",
    "HELD_OUT_SEQUENCES",
    "RECIPES",
    "SUBTASK_ORDERINGS",
    "ArmController",
    "ControllerGains",
    "UNSMOOTHED_GAINS",
    "ExpertStyle",
    "MotionContext",
    "ScriptedExpert",
    "contains_sequence",
    "rollout_expert",
    "sample_subtask_sequence",
]
