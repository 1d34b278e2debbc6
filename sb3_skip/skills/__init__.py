"""Skill extraction: windows, the trajectory classifier, the weighted skill model, checkpoints."""

from sb3_skip.skills.checkpoint import SkillCheckpoint
from sb3_skip.skills.classifier import WindowClassifier, train_classifier, trajectory_scores
from sb3_skip.skills.config import ExtractionConfig
from sb3_skip.skills.extraction import SkillExtractor, extract_skills
from sb3_skip.skills.model import BehaviourPrior, SkillModel, SkillModelConfig, build_model
from sb3_skip.skills.windows import StateNormalizer, WindowSampler

__all__ = [
    "BehaviourPrior",
    "ExtractionConfig",
    "SkillCheckpoint",
    "SkillExtractor",
    "SkillModel",
    "SkillModelConfig",
    "StateNormalizer",
    "WindowClassifier",
    "WindowSampler",
    "build_model",
    "extract_skills",
    "train_classifier",
    "trajectory_scores",
]
