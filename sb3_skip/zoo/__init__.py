"""RL Zoo integration: the project's algorithms in the zoo, packaged hyperparameters, training."""

from sb3_skip.zoo.train import CONFIG_DIR, register_zoo_algorithms, resolve_config, train

__all__ = ["CONFIG_DIR", "register_zoo_algorithms", "resolve_config", "train"]
