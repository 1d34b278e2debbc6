"""Skill extraction: windows, the trajectory classifier, the weighted skill model, checkpoints, prior refits."""

from sb3_skip.skills.checkpoint import SkillCheckpoint
from sb3_skip.skills.classifier import WindowClassifier, train_classifier, trajectory_scores
from sb3_skip.skills.config import ExtractionConfig
from sb3_skip.skills.extraction import SkillExtractor, extract_skills
from sb3_skip.skills.model import BehaviourPrior, SkillModel, SkillModelConfig, build_model
from sb3_skip.skills.prior_refit import PriorRefitConfig, PriorRefitter, refit_prior
from sb3_skip.skills.windows import StateNormalizer, WindowSampler

__all__ = [
    "BehaviourPrior",
    "ExtractionConfig",
    "PriorRefitConfig",
    "PriorRefitter",
    "SkillCheckpoint",
    "SkillExtractor",
    "SkillModel",
    "SkillModelConfig",
    "StateNormalizer",
    "WindowClassifier",
    "WindowSampler",
    "build_model",
    "extract_skills",
    "refit_prior",
    "train_classifier",
    "trajectory_scores",
]
