"""``sb3-skip train``: RL Zoo's own trainer with SkiP's algorithms and packaged hyperparameters.

The zoo fixes its ``--algo`` choices when it parses arguments, before ``--gym-packages`` imports
anything, so the project's algorithms are inserted into ``rl_zoo3``'s algorithm table first and
then the zoo's ``train()`` runs: its log folders, evaluation callback, checkpoints, ``-params``
overrides, TensorBoard and Optuna tuning all work as usual. ``--algo sac`` is SkiP's
prior-regularised SAC in skill space.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Sequence

import yaml

#: The packaged RL Zoo hyperparameter files (also reachable as the repository's zoo_configs/).
CONFIG_DIR = Path(__file__).resolve().parent.parent / "zoo_configs"


def _sample_prior_sac_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna search space of prior-regularised SAC (used by ``-optimize``)."""
    return {
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 1e-3, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [128, 256, 512]),
        "gamma": trial.suggest_categorical("gamma", [0.95, 0.98, 0.99, 0.995]),
        "tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
        "target_divergence": trial.suggest_float("target_divergence", 0.5, 10.0, log=True),
    }


def register_zoo_algorithms() -> None:
    """Make ``sac`` (and ``prior_sac``) mean SkiP's prior-regularised SAC inside RL Zoo."""
    from rl_zoo3 import hyperparams_opt
    from rl_zoo3.utils import ALGOS

    from sb3_skip.algos import PriorSAC

    for name in ("sac", "prior_sac"):
        ALGOS[name] = PriorSAC
        hyperparams_opt.HYPERPARAMS_SAMPLER[name] = _sample_prior_sac_params


def resolve_config(algo: str, env_id: str, skills: str | os.PathLike | None, folder: str | os.PathLike) -> Path:
    """Write the packaged hyperparameters of one algorithm and env, with the skills filled in.

    :param algo: zoo algorithm name with a packaged file (``sac``, ``tqc``, ``td3``, ``ppo``)
    :param env_id: a registered kitchen task id
    :param skills: skill checkpoint for the env wrapper (and for ``sac`` the prior); ``None`` = default
    :param folder: the zoo's log folder (``-f``); the resolved file goes to ``<folder>/.sb3_skip/``
    :return: the file to pass as ``--conf-file``
    """
    source = CONFIG_DIR / f"{algo}.yml"
    if not source.is_file():
        available = sorted(p.stem for p in CONFIG_DIR.glob("*.yml") if p.stem != "atomic_sac")
        raise ValueError(f"No packaged hyperparameters for --algo {algo}; available: {available}.")
    with open(source) as f:
        configs = yaml.load(f, Loader=yaml.UnsafeLoader)
    if env_id not in configs:
        raise ValueError(f"{source.name} has no entry for {env_id}; available: {sorted(configs)}.")
    entry = dict(configs[env_id])
    if skills is not None:
        skills = str(Path(skills).resolve())
        if not Path(skills).is_file():
            raise FileNotFoundError(f"No skill checkpoint at {skills}; run `sb3-skip extract` or omit --skills.")
    for wrapper in entry.get("env_wrapper", []) or []:
        for name, kwargs in wrapper.items():
            if name.endswith("SkillEnv") and isinstance(kwargs, dict):
                kwargs["skills"] = skills
    if "skills" in entry:
        entry["skills"] = skills
    out = Path(folder) / ".sb3_skip" / f"{algo}_{env_id}.yml"
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w") as f:
        yaml.dump({env_id: entry}, f)
    return out


def train(algo: str, env_id: str, skills: str | None, zoo_args: Sequence[str]) -> None:
    """Run RL Zoo's trainer on a packaged config.

    :param algo: zoo algorithm name (``sac`` = prior-regularised SAC)
    :param env_id: registered kitchen task id
    :param skills: skill checkpoint path, or ``None`` for the embedded default
    :param zoo_args: further arguments for ``rl_zoo3.train`` (``-n``, ``-f``, ``--seed``, ``-params`` ...)
    """
    import rl_zoo3.train

    import sb3_skip  # noqa: F401  (registers the kitchen ids)

    for flag in ("--algo", "--env", "--conf-file", "-conf", "--gym-packages"):
        if flag in zoo_args:
            raise ValueError(f"{flag} is set by sb3-skip train; pass it as an sb3-skip option instead.")
    register_zoo_algorithms()
    folder = "logs"
    for i, arg in enumerate(zoo_args):
        if arg in ("-f", "--log-folder") and i + 1 < len(zoo_args):
            folder = zoo_args[i + 1]
    conf = resolve_config(algo, env_id, skills, folder)
    argv = ["rl_zoo3.train", "--algo", algo, "--env", env_id, "--gym-packages", "sb3_skip", "--conf-file", str(conf), *zoo_args]
    saved = sys.argv
    sys.argv = argv
    try:
        rl_zoo3.train.train()
    finally:
        sys.argv = saved
