"""Prior-regularised SAC (SPiRL / SkiP skill execution)."""

from sb3_skip.algos.prior_sac.policies import PriorSACPolicy
from sb3_skip.algos.prior_sac.prior_sac import PriorSAC

__all__ = ["PriorSAC", "PriorSACPolicy"]
