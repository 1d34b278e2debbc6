"""Gymnasium wrappers: acting in a learned skill space."""

from sb3_skip.wrappers.skill_env import SkillEnv, load_skills

__all__ = ["SkillEnv", "load_skills"]
