"""RL Zoo integration: the project's algorithms in the zoo, packaged hyperparameters, training, evaluation.

:mod:`.evaluation` (``sb3-skip evaluate``) is imported on its own, not from here.
"""

from sb3_skip.zoo.train import CONFIG_DIR, register_zoo_algorithms, resolve_config, train

__all__ = ["CONFIG_DIR", "register_zoo_algorithms", "resolve_config", "train"]
