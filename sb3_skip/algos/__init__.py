"""SB3 algorithms of the project, in sb3-contrib style (one folder per algorithm)."""

from sb3_skip.algos.prior_sac import PriorSAC, PriorSACPolicy

__all__ = ["PriorSAC", "PriorSACPolicy"]
