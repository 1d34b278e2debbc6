"""``sb3-skip train``: RL Zoo's own trainer with SkiP's algorithms and packaged hyperparameters.

The zoo fixes its ``--algo`` choices when it parses arguments, before ``--gym-packages`` imports
anything, so the project's algorithms are inserted into ``rl_zoo3``'s algorithm table first and
then the zoo's ``train()`` runs: its log folders, evaluation callback, checkpoints, ``-params``
overrides, TensorBoard and Optuna tuning all work as usual. ``--algo sac`` is SkiP's
prior-regularised SAC in skill space.

The paper's two action-space baselines (docs/design.md section 9) run the same way, without the
skill env: ``--algo flat_sac`` (``flat_sac.yml``) is prior-regularised SAC toward a flat
single-step behaviour prior (``--skills`` from ``sb3-skip extract --model flat``, required), and
``--algo atomic_sac`` (``atomic_sac.yml``) is SB3 SAC whose actor a
:class:`~sb3_skip.algos.behaviour_cloning.BehaviourCloningCallback` pre-trains on the expert data of
``--bc-dataset``; with ``--reward preferences`` it is the Atomic Preferences (PEBBLE) baseline.
Their ``n_timesteps`` count env steps.

``--reward preferences`` (SkiP's skill execution from preferences) merges the packaged
``preferences.yml`` into the entry: a :class:`~sb3_skip.preferences.PreferenceRewardWrapper` after
the skill env (the agent gets the learned reward only) and a
:class:`~sb3_skip.preferences.PreferenceCallback` (query sessions, reward-model training,
relabelling), both pointed at one state folder. ``--reward sparse`` (the paper's ablation with a
learned sparse subtask-completion reward, same query budget) merges the ``sparse_reward`` block of
``preferences.yml`` instead: a :class:`~sb3_skip.preferences.SparseRewardWrapper` and a
:class:`~sb3_skip.preferences.SparseRewardCallback` (queries on single states, a subtask
classifier, the same relabelling and no-leak guarantees).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import inspect
import os
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from sb3_skip.envs.kitchen import TASKS
from sb3_skip.envs.registration import GENERIC_ENV_ID, GENERIC_HORIZON

#: The packaged RL Zoo hyperparameter files (also reachable as the repository's zoo_configs/).
CONFIG_DIR = Path(__file__).resolve().parent.parent / "zoo_configs"
#: Packaged files that are not one algorithm's hyperparameters.
_NOT_ALGORITHMS = ("preferences",)
#: The reward sources of ``sb3-skip train --reward``.
REWARDS = ("true", "preferences", "sparse")
#: Zoo algorithms with a replay buffer (the preference callback relabels it).
OFF_POLICY = ("sac", "prior_sac", "tqc", "td3", "atomic_sac", "flat_sac")
#: Algorithms whose prior must be a flat behaviour prior given with ``--skills``.
FLAT_PRIOR = ("flat_sac",)
#: How to make the flat prior (in the error when it is missing).
FLAT_PRIOR_COMMAND = "sb3-skip extract --model flat --expert-only --weighting none --dataset data/kitchen-noisy-v0 --out flat.pt"
#: Keys of ``preferences.yml`` that the env wrapper needs too.
_WRAPPER_KEYS = {"n_members": "n_members", "hidden": "hidden", "n_layers": "n_layers", "reward_seed": "seed"}


class LearnedRewardKind(NamedTuple):
    """How ``--reward`` of a learned reward is wired into a zoo entry.

    :param name: what its settings are called in errors
    :param block: its settings block in ``preferences.yml``
    :param folder: default state folder under the log folder
    :param wrapper: the env wrapper's class path
    :param callback: the callback's class path
    """

    name: str
    block: str
    folder: str
    wrapper: str
    callback: str


#: The learned rewards of ``--reward``: SkiP's preferences and the ablation's sparse subtask reward.
LEARNED_REWARDS = {
    "preferences": LearnedRewardKind(
        "preference",
        "default",
        "preferences",
        "sb3_skip.preferences.reward_wrapper.PreferenceRewardWrapper",
        "sb3_skip.preferences.callback.PreferenceCallback",
    ),
    "sparse": LearnedRewardKind(
        "sparse-reward",
        "sparse_reward",
        "sparse_reward",
        "sb3_skip.preferences.sparse_reward.SparseRewardWrapper",
        "sb3_skip.preferences.sparse_reward.SparseRewardCallback",
    ),
}


def _sample_prior_sac_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna search space of prior-regularised SAC (used by ``-optimize``)."""
    return {
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 1e-3, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [128, 256, 512]),
        "gamma": trial.suggest_categorical("gamma", [0.95, 0.98, 0.99, 0.995]),
        "tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
        "target_divergence": trial.suggest_float("target_divergence", 0.5, 10.0, log=True),
        "prior_std_scale": trial.suggest_categorical("prior_std_scale", [1.0, 1.5, 2.0, 3.0]),
    }


def register_zoo_algorithms() -> None:
    """Make ``sac`` (and ``prior_sac``, ``flat_sac``) mean prior-regularised SAC inside RL Zoo, ``atomic_sac`` SB3's SAC."""
    from rl_zoo3 import hyperparams_opt
    from rl_zoo3.utils import ALGOS
    from stable_baselines3 import SAC

    from sb3_skip.algos import PriorSAC

    for name in ("sac", "prior_sac", "flat_sac"):
        ALGOS[name] = PriorSAC
        hyperparams_opt.HYPERPARAMS_SAMPLER[name] = _sample_prior_sac_params
    ALGOS["atomic_sac"] = SAC
    hyperparams_opt.HYPERPARAMS_SAMPLER["atomic_sac"] = hyperparams_opt.sample_sac_params


def _items(value: Any) -> list[Any]:
    """A zoo ``env_wrapper`` / ``callback`` value as a list."""
    return [] if not value else list(value) if isinstance(value, list) else [value]


def _named(entries: Any, suffix: str) -> list[dict[str, Any]]:
    """The keyword dicts of the wrappers / callbacks whose class path ends with ``suffix``."""
    return [
        kwargs
        for item in _items(entries)
        if isinstance(item, dict)
        for name, kwargs in item.items()
        if name.endswith(suffix) and isinstance(kwargs, dict)
    ]


def in_skill_space(entry: dict[str, Any]) -> bool:
    """Whether a zoo entry acts in skill space (its env is wrapped in the skill env)."""
    return any(str(next(iter(w)) if isinstance(w, dict) else w).endswith("SkillEnv") for w in _items(entry.get("env_wrapper")))


def _learned_reward_settings(configs: dict[str, Any], block: str, skill_space: bool, env_id: str) -> dict[str, Any]:
    """A block of ``preferences.yml`` with its overrides: ``atomic`` (no skill env), then the env id's block.

    The ``sparse_reward`` block takes only the overrides of keys it has (the budget and schedule they
    share), so an env block sets the label budget of both learned rewards.
    """
    base = dict(configs[block])
    overrides = {**({} if skill_space else configs.get("atomic") or {}), **(configs.get(env_id) or {})}
    if block != "default":
        overrides = {k: v for k, v in overrides.items() if k in base}
    return {**base, **overrides}


def _preference_configs() -> dict[str, Any]:
    with open(CONFIG_DIR / "preferences.yml") as f:
        return yaml.load(f, Loader=yaml.UnsafeLoader)


def shipped_preference_settings(env_id: str, reward: str = "preferences", skill_space: bool = True) -> dict[str, Any]:
    """The settings of a learned reward that ``sb3-skip train`` uses on ``env_id`` when no flag overrides them.

    :param env_id: a kitchen task id
    :param reward: a key of :data:`LEARNED_REWARDS`: ``preferences`` or ``sparse``
    :param skill_space: whether the agent acts in skill space (else ``preferences.yml``'s ``atomic`` block applies)
    :return: the reward's block of ``preferences.yml`` merged with its overrides (``label_budget``, ``query_batch``, ...)
    """
    return _learned_reward_settings(_preference_configs(), LEARNED_REWARDS[reward].block, skill_space, env_id)


def zoo_env_kwargs(zoo_args: Sequence[str]) -> dict[str, Any]:
    """The ``--env-kwargs`` among RL Zoo's arguments, parsed as the zoo parses them (``key:value``)."""
    from rl_zoo3.utils import StoreDict

    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--env-kwargs", type=str, nargs="+", action=StoreDict, default={})
    try:
        known, _ = parser.parse_known_args(list(zoo_args))
    except Exception as error:  # eval() of a value: any error is the user's expression
        raise ValueError(
            f"Could not read --env-kwargs: {error}. Write each as key:value, e.g. \"subtasks:['kettle']\"."
        ) from error
    return dict(known.env_kwargs or {})


def task_subtasks(env_id: str, env_kwargs: dict[str, Any] | None = None) -> list[str] | None:
    """The ordered subtasks a kitchen env id scores: ``env_kwargs["subtasks"]`` if given, else the task's.

    :param env_id: a registered kitchen task id or the generic ``KitchenTask-v0``
    :param env_kwargs: the env's keyword arguments (``--env-kwargs``)
    :return: the subtask names, or None for an env id that is not a kitchen task
    """
    from sb3_skip.envs.kitchen import KitchenTaskEnv, validate_subtasks

    registered = next((list(t.subtasks) for t in TASKS.values() if t.env_id == env_id), None)
    if registered is None and env_id != GENERIC_ENV_ID:
        return None
    given = (env_kwargs or {}).get("subtasks")
    if given is None:
        default = inspect.signature(KitchenTaskEnv).parameters["subtasks"].default
        return registered if registered is not None else list(default)
    return list(validate_subtasks(given))


def add_preferences(
    entry: dict[str, Any],
    algo: str,
    env_id: str,
    options: dict[str, Any],
    reward: str = "preferences",
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Add a learned reward's env wrapper and callback to a resolved zoo entry (in place).

    :param entry: the algorithm's entry for ``env_id``
    :param algo: the zoo algorithm (must have a replay buffer)
    :param env_id: the kitchen task id
    :param options: ``state_dir`` (required), ``teacher``, ``seed``, ``teacher_kwargs`` (preferences: the
        teacher's noise settings, e.g. ``{"eps_mistake": 0.3}``) and any key of the reward's block of
        ``preferences.yml`` (``label_budget``, ``query_batch``, ``session_every``, ...); None values keep the file's
    :param reward: a key of :data:`LEARNED_REWARDS`: ``preferences`` or ``sparse``
    :param env_kwargs: the env's ``--env-kwargs``; their ``subtasks`` are the ones the teacher scores
    :return: the callback's keyword arguments
    """

    kind = LEARNED_REWARDS[reward]
    if algo not in OFF_POLICY:
        raise ValueError(
            f"--reward {reward} needs an off-policy algorithm with a replay buffer ({', '.join(OFF_POLICY)}), got --algo {algo}."
        )
    settings = _learned_reward_settings(_preference_configs(), kind.block, in_skill_space(entry), env_id)
    options = dict(options)
    state_dir = Path(options.pop("state_dir")).resolve()
    extra = {"teacher", "seed"} | ({"teacher_kwargs"} if reward == "preferences" else set())
    unknown = sorted(set(options) - set(settings) - extra)
    if unknown:
        raise ValueError(f"Unknown {kind.name} settings {unknown}; preferences.yml ({kind.block}) has {sorted(settings)}.")
    settings.update({k: v for k, v in options.items() if v is not None})
    reward_model_path = str(state_dir / "reward_model.pt")
    subtasks = task_subtasks(env_id, env_kwargs)
    if subtasks is None:
        raise ValueError(
            f"--reward {reward} needs a kitchen task env (a registered task id, or {GENERIC_ENV_ID} with "
            f'--env-kwargs "subtasks:[...]"), got {env_id}.'
        )
    wrapper = {"reward_model_path": reward_model_path, **{new: settings[old] for old, new in _WRAPPER_KEYS.items()}}
    if reward == "sparse":
        wrapper["n_subtasks"] = len(subtasks)
    else:
        wrapper["reward_offset"] = settings["reward_offset"]
        # RUNE's bonus needs each step's ensemble disagreement from the wrapper.
        wrapper["record_disagreement"] = float(settings.get("exploration_bonus") or 0.0) > 0
    entry["env_wrapper"] = [*_items(entry.get("env_wrapper")), {kind.wrapper: wrapper}]
    callback = {
        "teacher": settings.pop("teacher", "scripted"),
        "seed": int(settings.pop("seed", 0) or 0),
        **settings,
        "state_dir": str(state_dir),
        "reward_model_path": reward_model_path,
        "subtasks": subtasks,
        "task": env_id if env_id != GENERIC_ENV_ID else f"{env_id}: {', '.join(subtasks)}",
    }
    entry["callback"] = [*_items(entry.get("callback")), {kind.callback: callback}]
    # A bad setting (e.g. a teacher the sparse reward has not) fails now, not after the envs started.
    module, _, name = kind.callback.rpartition(".")
    getattr(importlib.import_module(module), name)(**callback)
    return callback


def check_flat_prior(algo: str, skills: str | None) -> None:
    """Refuse a missing or skill (not flat) checkpoint for an algorithm regularised toward a flat prior."""
    if skills is None:
        raise ValueError(
            f"--algo {algo} needs a flat behaviour-prior checkpoint (there is no embedded one): make it "
            f"from the dataset's expert data with `{FLAT_PRIOR_COMMAND}` and pass --skills flat.pt."
        )
    from sb3_skip.skills.checkpoint import SkillCheckpoint

    kind = SkillCheckpoint.load(skills).config.kind
    if kind != "flat":
        raise ValueError(f"{skills} is a {kind} checkpoint; --algo {algo} needs a flat behaviour prior: `{FLAT_PRIOR_COMMAND}`.")


def add_behaviour_cloning(entry: dict[str, Any], algo: str, options: dict[str, Any], preferences: bool) -> None:
    """Fill the entry's behaviour-cloning pre-training (``dataset``, ``gradient_steps``) in place.

    :param entry: the algorithm's entry
    :param algo: the zoo algorithm
    :param options: ``dataset`` and ``gradient_steps``; None values keep the file's
    :param preferences: the run learns from preferences (the PEBBLE baseline, which pre-trains)
    """
    from sb3_skip.data.dataset import resolve_dataset_path

    options = {k: v for k, v in options.items() if v is not None}
    callbacks = _named(entry.get("callback"), "BehaviourCloningCallback")
    if options and not callbacks:
        raise ValueError(
            f"--bc-dataset and --bc-steps apply to algorithms pre-trained by behaviour cloning (atomic_sac), not --algo {algo}."
        )
    for kwargs in callbacks:
        if "dataset" in options:
            resolve_dataset_path(options["dataset"])  # a clear error now, not after the envs started
            path = Path(options["dataset"])
            kwargs["dataset"] = str(path.resolve()) if path.exists() else str(options["dataset"])
        kwargs["gradient_steps"] = int(options.get("gradient_steps", kwargs.get("gradient_steps", 10_000)))
        if preferences and kwargs.get("dataset") is None and kwargs["gradient_steps"] > 0:
            raise ValueError(
                f"--algo {algo} --reward preferences is the Atomic Preferences (PEBBLE) baseline: its actor "
                "is pre-trained by behaviour cloning on the expert data; pass --bc-dataset DIR (the "
                "`sb3-skip collect` dataset), or --bc-steps 0 to train without pre-training."
            )


def resolve_config(
    algo: str,
    env_id: str,
    skills: str | os.PathLike | None,
    folder: str | os.PathLike,
    preferences: dict[str, Any] | None = None,
    bc: dict[str, Any] | None = None,
    reward: str = "preferences",
    env_kwargs: dict[str, Any] | None = None,
) -> Path:
    """Write the packaged hyperparameters of one algorithm and env, with the skills filled in.

    :param algo: zoo algorithm name with a packaged file (``sac``, ``tqc``, ``td3``, ``ppo``, ``atomic_sac``, ``flat_sac``)
    :param env_id: a registered kitchen task id
    :param skills: skill checkpoint for the env wrapper (and for ``sac`` the prior; for ``flat_sac`` the flat prior,
        required); ``None`` = default
    :param folder: the zoo's log folder (``-f``); the resolved file goes to ``<folder>/.sb3_skip/``
    :param preferences: learn the reward from preferences with these options (see :func:`add_preferences`);
        None trains on the env's true reward
    :param bc: behaviour-cloning pre-training options (see :func:`add_behaviour_cloning`)
    :param reward: with ``preferences`` options, which learned reward: ``preferences`` or ``sparse``
    :param env_kwargs: the env's ``--env-kwargs`` (a learned reward's teacher scores their ``subtasks``)
    :return: the file to pass as ``--conf-file``
    """
    source = CONFIG_DIR / f"{algo}.yml"
    if not source.is_file():
        available = sorted(p.stem for p in CONFIG_DIR.glob("*.yml") if p.stem not in _NOT_ALGORITHMS)
        raise ValueError(f"No packaged hyperparameters for --algo {algo}; available: {available}.")
    with open(source) as f:
        configs = yaml.load(f, Loader=yaml.UnsafeLoader)
    if env_id == GENERIC_ENV_ID and env_id not in configs:
        # Any ordered subtask list (``--env-kwargs "subtasks:[...]"``) trains with the settings of the
        # packaged task whose horizon the generic id has (280 env steps).
        env_id_of_settings = next(t.env_id for t in TASKS.values() if t.horizon == GENERIC_HORIZON)
    else:
        env_id_of_settings = env_id
    if env_id_of_settings not in configs:
        raise ValueError(f"{source.name} has no entry for {env_id}; available: {sorted(configs)}.")
    entry = dict(configs[env_id_of_settings])
    if skills is not None:
        skills = str(Path(skills).resolve())
        if not Path(skills).is_file():
            raise FileNotFoundError(f"No skill checkpoint at {skills}; run `sb3-skip extract` or omit --skills.")
    if algo in FLAT_PRIOR:
        check_flat_prior(algo, skills)
    for wrapper in entry.get("env_wrapper", []) or []:
        for name, kwargs in wrapper.items():
            if name.endswith("SkillEnv") and isinstance(kwargs, dict):
                kwargs["skills"] = skills
    if "skills" in entry:
        entry["skills"] = skills
    add_behaviour_cloning(entry, algo, bc or {}, preferences is not None)
    if preferences is not None:
        add_preferences(entry, algo, env_id, preferences, reward, env_kwargs)
    out = Path(folder) / ".sb3_skip" / f"{algo}_{env_id}.yml"
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w") as f:
        yaml.dump({env_id: entry}, f)
    return out


def default_state_dir(folder: str | os.PathLike, algo: str, env_id: str, seed: int | None, reward: str = "preferences") -> Path:
    """Where a learned-reward run keeps its labels, model and state unless told otherwise.

    :return: ``<folder>/<preferences|sparse_reward>/<algo>_<env_id>[_seed<seed>]``
    """
    suffix = "" if seed is None else f"_seed{seed}"
    return Path(folder) / LEARNED_REWARDS[reward].folder / f"{algo}_{env_id}{suffix}"


def train(
    algo: str,
    env_id: str,
    skills: str | None,
    zoo_args: Sequence[str],
    reward: str = "true",
    preferences: dict[str, Any] | None = None,
    bc: dict[str, Any] | None = None,
) -> None:
    """Run RL Zoo's trainer on a packaged config.

    :param algo: zoo algorithm name (``sac`` = prior-regularised SAC)
    :param env_id: registered kitchen task id
    :param skills: skill checkpoint path, or ``None`` for the embedded default
    :param zoo_args: further arguments for ``rl_zoo3.train`` (``-n``, ``-f``, ``--seed``, ``-params`` ...)
        ``-i MODEL.zip`` continues that agent for ``-n`` more steps, counting on from its own step
        count (and its replay buffer with ``--save-replay-buffer``)
    :param reward: ``true`` (the env's reward), ``preferences`` (learned from a teacher's preferences) or
        ``sparse`` (the ablation: a learned sparse subtask-completion reward)
    :param preferences: with a learned reward: ``teacher``, ``state_dir`` (default
        ``<log folder>/<preferences|sparse_reward>/<algo>_<env>[_seed<seed>]``; an existing state there is
        resumed) and overrides of the reward's block of ``preferences.yml`` (``label_budget``, ``query_batch``, ...)
    :param bc: behaviour-cloning pre-training of ``atomic_sac``: ``dataset`` (folder or Minari id) and
        ``gradient_steps``
    """
    import rl_zoo3.train

    import sb3_skip  # noqa: F401  (registers the kitchen ids)

    for flag in ("--algo", "--env", "--conf-file", "-conf", "--gym-packages"):
        if flag in zoo_args:
            raise ValueError(f"{flag} is set by sb3-skip train; pass it as an sb3-skip option instead.")
    register_zoo_algorithms()
    if reward not in REWARDS:
        raise ValueError(f"Unknown --reward {reward!r}; valid: {list(REWARDS)}.")
    folder, seed = "logs", None
    for i, arg in enumerate(zoo_args):
        if arg in ("-f", "--log-folder") and i + 1 < len(zoo_args):
            folder = zoo_args[i + 1]
        if arg == "--seed" and i + 1 < len(zoo_args):
            seed = int(zoo_args[i + 1])
    options = None
    if reward in LEARNED_REWARDS:
        options = dict(preferences or {})
        if not options.get("state_dir"):
            options["state_dir"] = str(default_state_dir(folder, algo, env_id, seed, reward))
        if options.get("seed") is None and seed is not None:
            options["seed"] = seed
    elif preferences:
        raise ValueError("Preference options apply only with --reward preferences or sparse.")
    conf = resolve_config(algo, env_id, skills, folder, options, bc, reward=reward, env_kwargs=zoo_env_kwargs(zoo_args))
    argv = ["rl_zoo3.train", "--algo", algo, "--env", env_id, "--gym-packages", "sb3_skip", "--conf-file", str(conf), *zoo_args]
    saved = sys.argv
    sys.argv = argv
    try:
        with _no_best_model(reward in LEARNED_REWARDS), _continued_step_count(continues_training(zoo_args)):
            rl_zoo3.train.train()
    finally:
        sys.argv = saved


def continues_training(zoo_args: Sequence[str]) -> bool:
    """Whether RL Zoo's arguments continue a saved agent (``-i`` / ``--trained-agent`` with a path)."""
    for i, arg in enumerate(zoo_args):
        if arg in ("-i", "--trained-agent") and i + 1 < len(zoo_args) and zoo_args[i + 1]:
            return True
        if arg.startswith("--trained-agent=") and arg.split("=", 1)[1]:
            return True
    return False


@contextlib.contextmanager
def _continued_step_count(active: bool) -> Iterator[None]:
    """While ``active``, a continued agent (``-i``) keeps counting its steps: ``-n N`` trains N more.

    The zoo calls ``model.learn`` with SB3's default ``reset_num_timesteps=True``, which would restart
    a loaded agent at step 0: its ``learning_starts`` steps of random actions again, its evaluations
    and logs from 0, and an env-step budget that no longer adds up across the parts of a long run.
    The preference callback keeps its own step count in its state, so only the agent's needs keeping.
    With ``--save-replay-buffer`` on every part, the zoo loads the buffer saved beside the model.
    """
    if not active:
        yield
        return
    import rl_zoo3.exp_manager as exp_manager

    original = exp_manager.ExperimentManager.learn

    def learn_on(self: Any, model: Any) -> None:
        model.learn = functools.partial(model.learn, reset_num_timesteps=False)
        try:
            original(self, model)
        finally:
            del model.learn  # the instance attribute; the class's method again (for saving)

    exp_manager.ExperimentManager.learn = learn_on
    try:
        yield
    finally:
        exp_manager.ExperimentManager.learn = original


@contextlib.contextmanager
def _no_best_model(active: bool) -> Iterator[None]:
    """Keep the zoo's evaluations but not its ``best_model.zip`` while ``active``.

    The zoo's evaluation callback ranks models by the evaluation env's episode return, which is the
    true task reward. A model chosen with it is not a result of learning from a learned reward, so
    runs with ``--reward preferences|sparse`` keep only the final model (and ``evaluations.npz``,
    the learning curve).
    """
    if not active:
        yield
        return
    import rl_zoo3.exp_manager as exp_manager

    original = exp_manager.EvalCallback

    def curve_only(*args: Any, **kwargs: Any) -> Any:
        kwargs.update(best_model_save_path=None, callback_on_new_best=None)
        return original(*args, **kwargs)

    exp_manager.EvalCallback = curve_only
    try:
        yield
    finally:
        exp_manager.EvalCallback = original
