"""Human feedback: label stores shared with people and simulated teachers."""

from sb3_skip.feedback.labels import LABELS, TrajectoryLabelStore
from sb3_skip.feedback.teachers import SourceTeacher

__all__ = ["LABELS", "SourceTeacher", "TrajectoryLabelStore"]
