"""The benchmark grid: methods, tasks, profiles, and the one ``sb3-skip train`` command of a run.

Wang et al., "Skill Preferences" (SkiP), CoRL 2021, section 5 (Figure 3 and the ablations): SkiP,
SkiP with 3x labels, SkiP without feedback in extraction, SkiP with a learned sparse reward,
the flat prior, atomic preferences (PEBBLE) and the SPiRL oracle on six kitchen tasks.

Every run of the grid is the same ``sb3-skip train`` a user would type (RL Zoo underneath); a
method only chooses the algorithm, the skill checkpoint and the reward source. Budgets count env
steps; skill-space methods get ``env_steps / H`` agent steps.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

from sb3_skip.envs.kitchen import TASKS

#: Env steps per skill (agent) step of the skill-space methods.
H = 10
#: The skill (or behaviour-prior) checkpoints a method can use, by key; see :func:`skill_sources`.
SKILL_KEYS = ("skip", "none", "oracle", "flat")


@dataclass(frozen=True)
class Method:
    """One line of the paper's figures.

    :param name: identifier used in run ids and on the command line
    :param label: name in plots and tables
    :param algo: the ``sb3-skip train --algo``
    :param skills: key of the skill checkpoint (:data:`SKILL_KEYS`), or None for none
    :param reward: ``true``, ``preferences`` or ``sparse`` (``sb3-skip train --reward``)
    :param label_factor: label budget (and query batch) multiplier over the profile's
    :param atomic: acts in the atomic action space (agent step = env step) rather than in skill space
    :param needs_dataset: the run reads the offline dataset itself (behaviour-cloning pre-training)
    :param labels: a label budget of its own (instead of the profile's times ``label_factor``)
    :param query_batch: queries per session of its own (instead of the profile's times ``label_factor``)
    :param train_args: further ``sb3-skip train`` arguments of the method (e.g. SURF's flags)
    """

    name: str
    label: str
    algo: str
    skills: str | None
    reward: str
    label_factor: int = 1
    atomic: bool = False
    needs_dataset: bool = False
    labels: int | None = None
    query_batch: int | None = None
    train_args: tuple[str, ...] = ()

    @property
    def steps_per_agent_step(self) -> int:
        return 1 if self.atomic else H


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("skip", "SkiP", "sac", "skip", "preferences"),
        Method("skip-3x", "SkiP 3x labels", "sac", "skip", "preferences", label_factor=3),
        Method("skip-no-feedback", "SkiP w/o extraction feedback", "sac", "none", "preferences"),
        Method("skip-sparse", "SkiP + learned sparse reward", "sac", "skip", "sparse"),
        Method("flat-prior", "flat prior (true reward)", "flat_sac", "flat", "true", atomic=True),
        Method("atomic-pref", "atomic preferences (PEBBLE)", "atomic_sac", None, "preferences", atomic=True, needs_dataset=True),
        Method("oracle", "SPiRL oracle (true reward)", "sac", "oracle", "true"),
        Method("skip-true-reward", "SkiP skills, true reward", "sac", "skip", "true"),
    )
}

#: Label budgets of the label-efficiency curve (profile ``labels``).
LABEL_CURVE_BUDGETS = (50, 100, 150, 200, 400)
#: Query sessions the curve spreads each budget over: those of 200k env steps with the default
#: schedule (the first at 50k, then every 33,330), which with 128 queries each ask 640 labels.
LABEL_CURVE_SESSIONS = 5
#: The additions on the curve, by method prefix: their ``sb3-skip train`` arguments and their names.
#: SURF: pseudo-labels above 0.99 confidence, crops of up to 2 of 5 skills; RUNE: beta_0 0.05 (its
#: paper's); QPA: uniform queries from the last 10 episodes, half of each RL batch from the last 200
#: agent steps (about 10 episodes).
CURVE_ADDITIONS: dict[str, tuple[str, tuple[str, ...]]] = {
    "skip": ("SkiP", ()),
    "surf": ("SkiP + SURF", ("--pseudo-labels", "0.99", "--crop", "2")),
    "rune": ("SkiP + RUNE", ("--exploration-bonus", "0.05")),
    "qpa": ("SkiP + QPA", ("--sampling", "uniform", "--query-pool", "10", "--hybrid-replay", "0.5")),
}


def _curve_methods() -> list[Method]:
    methods = []
    for prefix, (label, args) in CURVE_ADDITIONS.items():
        for budget in LABEL_CURVE_BUDGETS:
            methods.append(
                Method(
                    f"{prefix}-l{budget}",
                    f"{label}, {budget} labels",
                    "sac",
                    "skip",
                    "preferences",
                    labels=budget,
                    query_batch=-(-budget // LABEL_CURVE_SESSIONS),
                    train_args=args,
                )
            )
    return methods


METHODS.update({m.name: m for m in _curve_methods()})


@dataclass(frozen=True)
class Profile:
    """A grid and its budget.

    :param name: ``quick``, ``suite``, ``labels`` or ``paper``
    :param methods: method names (keys of :data:`METHODS`)
    :param tasks: task codes (``m``, ``k``, ``mk``, ``kb``, ``mkb``, ``kbc``)
    :param seeds: seeds per method and task
    :param env_steps: training budget of every run, in env steps
    :param label_budget: execution labels of a preference run (times the method's ``label_factor``);
        None = each task's shipped budget (``preferences.yml``, as ``sb3-skip train`` uses it)
    :param query_batch: queries per session (times ``label_factor``); None = each task's shipped batch
    :param eval_every: env steps between evaluations
    :param eval_episodes: deterministic evaluation episodes per evaluation
    :param final_episodes: episodes of the final model's evaluation, deterministic and stochastic
        (``sb3-skip evaluate`` after training); 0 = none
    :param seeds_by_method: other seeds for some methods (e.g. one seed of a reference method)
    :param note: how the budget was chosen (goes into docs/results.md)
    """

    name: str
    methods: tuple[str, ...]
    tasks: tuple[str, ...]
    seeds: tuple[int, ...]
    env_steps: int
    label_budget: int | None = 1000
    query_batch: int | None = 128
    eval_every: int = 10_000
    eval_episodes: int = 10
    final_episodes: int = 0
    seeds_by_method: dict[str, tuple[int, ...]] = field(default_factory=dict)
    note: str = ""


PROFILES: dict[str, Profile] = {
    "quick": Profile(
        "quick",
        methods=("skip", "skip-no-feedback", "oracle"),
        tasks=("m", "k"),
        seeds=(0,),
        env_steps=100_000,
        note="100k env steps per run (the first 50k are the prior warm-up of the skill-space SAC), sized for "
        "about an hour on an otherwise idle 2-core machine: six single-threaded runs, two at a time "
        "(`sb3-skip quickstart`, 80k env steps of the same kind, uses about 8 CPU-minutes). Wall and CPU minutes "
        "of each run are in results.csv.",
    ),
    "suite": Profile(
        "suite",
        methods=("skip", "skip-true-reward"),
        tasks=tuple(TASKS),
        seeds=(0, 1, 2),
        env_steps=300_000,
        label_budget=None,
        query_batch=None,
        final_episodes=50,
        seeds_by_method={"skip-true-reward": (0,)},
        note="The arbiter of the shipped defaults: SkiP from preferences (scripted teacher) on the six tasks, "
        "3 seeds, 300k env steps and each task's shipped label budget (preferences.yml: at most 1,000), the skills' own prior-regularised SAC on the "
        "true reward beside it (seed 0; more with --seeds). Each final model is evaluated for 50 episodes, "
        "deterministic and stochastic. A run takes 50-65 minutes on one core (two side by side on 2 cores).",
    ),
    "labels": Profile(
        "labels",
        methods=tuple(f"{kind}-l{budget}" for kind in CURVE_ADDITIONS for budget in LABEL_CURVE_BUDGETS),
        tasks=("m", "k", "mk"),
        seeds=(0, 1, 2),
        env_steps=200_000,
        final_episodes=50,
        note="The label-efficiency curve: SkiP from preferences at 50, 100, 150, 200 and 400 labels, each budget "
        "spread over the five query sessions of 200k env steps (five sessions of 128 ask 640 labels), alone and "
        "with SURF (pseudo-labels, temporal cropping), RUNE (exploration bonus) or QPA (policy-aligned "
        "queries, hybrid replay), on the three solved tasks, 3 seeds; final models evaluated for 50 episodes, "
        "deterministic and stochastic. A run takes about 50 minutes on one core (--methods narrows the grid).",
    ),
    "paper": Profile(
        "paper",
        methods=("skip", "skip-3x", "skip-no-feedback", "skip-sparse", "flat-prior", "atomic-pref", "oracle"),  # Figure 3
        tasks=tuple(TASKS),
        seeds=(0, 1, 2),
        env_steps=1_500_000,
        label_budget=1000,
        note="The paper's budget: 1.5M env steps per run and 1,000 execution labels (3,000 for SkiP 3x). "
        "On a 2-core machine one run takes about 4-5 hours (about 6k env steps per minute per core).",
    ),
}


@dataclass(frozen=True)
class RunSpec:
    """One cell of the grid: a method on a task with a seed and a budget.

    :param method: method name
    :param task: task code
    :param seed: seed
    :param env_steps: budget in env steps
    :param label_budget: execution labels (preference / sparse runs; already multiplied)
    :param query_batch: queries per session (already multiplied)
    :param eval_every: env steps between evaluations
    :param eval_episodes: episodes per evaluation
    """

    method: str
    task: str
    seed: int
    env_steps: int
    label_budget: int = 1000
    query_batch: int = 128
    eval_every: int = 10_000
    eval_episodes: int = 10
    extra: tuple[str, ...] = field(default=())
    final_episodes: int = 0

    @property
    def run_id(self) -> str:
        return f"{self.method}__{self.task}__seed{self.seed}"

    @property
    def env_id(self) -> str:
        return TASKS[self.task].env_id

    def to_dict(self) -> dict:
        return {**asdict(self), "extra": list(self.extra)}

    @classmethod
    def from_dict(cls, data: dict) -> RunSpec:
        return cls(**{**data, "extra": tuple(data.get("extra", ()))})


def build_grid(
    profile: Profile,
    methods: list[str] | None = None,
    tasks: list[str] | None = None,
    seeds: list[int] | None = None,
    env_steps: int | None = None,
    train_args: list[str] | None = None,
    label_budget: int | None = None,
    query_batch: int | None = None,
) -> list[RunSpec]:
    """The runs of a profile, optionally narrowed (``methods`` / ``tasks`` / ``seeds``) or resized.

    :param train_args: further ``sb3-skip train`` arguments of every run (e.g. ``-params KEY:VALUE``),
        to measure a candidate default: they are part of each run's spec
    :param label_budget: execution labels of every run without a budget of its own, instead of the
        profile's (e.g. 1000 to go on with a store made before a task's shipped budget changed)
    :param query_batch: queries per session of those runs, instead of the profile's

    :return: run specs, ordered task by task, seed by seed, method by method (so a partly finished
        grid has whole comparisons first)
    """
    methods = list(methods or profile.methods)
    tasks = list(tasks or profile.tasks)
    for name in methods:
        if name not in METHODS:
            raise ValueError(f"Unknown method {name!r}; valid: {sorted(METHODS)}.")
    for code in tasks:
        if code not in TASKS:
            raise ValueError(f"Unknown task {code!r}; valid: {list(TASKS)}.")
    budget = env_steps or profile.env_steps
    if budget < H:
        raise ValueError(f"A run needs at least {H} env steps, got {budget}.")
    runs = []
    seeds_of = {name: list(seeds if seeds is not None else profile.seeds_by_method.get(name, profile.seeds)) for name in methods}
    for code in tasks:
        for seed in sorted({s for name in methods for s in seeds_of[name]}):
            for name in methods:
                if seed not in seeds_of[name]:
                    continue
                method = METHODS[name]
                labels, batch = _label_settings(
                    method, code, label_budget or profile.label_budget, query_batch or profile.query_batch
                )
                runs.append(
                    RunSpec(
                        name,
                        code,
                        seed,
                        budget,
                        labels,
                        batch,
                        profile.eval_every,
                        profile.eval_episodes,
                        tuple(train_args or ()),
                        profile.final_episodes,
                    )
                )
    return runs


def _label_settings(method: Method, task: str, label_budget: int | None, query_batch: int | None) -> tuple[int, int]:
    """A run's label budget and query batch: the method's own, else the given ones times its
    ``label_factor``; a given None is the task's shipped value (``preferences.yml``)."""
    if None in (label_budget, query_batch) and not (method.labels and method.query_batch):
        from sb3_skip.zoo.train import shipped_preference_settings

        shipped = shipped_preference_settings(TASKS[task].env_id, skill_space=not method.atomic)
        label_budget = label_budget or shipped["label_budget"]
        query_batch = query_batch or shipped["query_batch"]
    return (
        method.labels or label_budget * method.label_factor,
        method.query_batch or query_batch * method.label_factor,
    )


def train_command(spec: RunSpec, log_folder: str | Path, skills: str | None, dataset: str | None = None) -> list[str]:
    """The ``sb3-skip train`` arguments (after ``sb3-skip``) of one run.

    :param spec: the run
    :param log_folder: the zoo's ``-f``
    :param skills: the checkpoint for the method's skill key (None: the embedded default skills, or
        none for a method without skills)
    :param dataset: the offline dataset, for methods that pre-train on it
    """
    method = METHODS[spec.method]
    scale = method.steps_per_agent_step
    agent_steps = max(1, spec.env_steps // scale)
    eval_freq = max(1, spec.eval_every // scale)
    args = ["train", "--algo", method.algo, "--env", spec.env_id, "--reward", method.reward]
    if skills is not None:
        args += ["--skills", str(skills)]
    if method.reward != "true":
        args += ["--teacher", "scripted", "--label-budget", str(spec.label_budget), "--query-batch", str(spec.query_batch)]
    if method.needs_dataset:
        if dataset is None:
            raise ValueError(f"Method {spec.method} pre-trains on the offline dataset: pass --dataset.")
        args += ["--bc-dataset", str(dataset)]
    args += [
        "-n",
        str(agent_steps),
        "-f",
        str(log_folder),
        "--seed",
        str(spec.seed),
        "--eval-freq",
        str(eval_freq),
        "--eval-episodes",
        str(spec.eval_episodes),
        "--num-threads",
        "1",
        *method.train_args,
        *spec.extra,
    ]
    return args


_SAFE = re.compile(r"^[A-Za-z0-9_.+-]+$")


def check_run_id(run_id: str) -> str:
    """Reject run ids that could escape the results folder."""
    if not _SAFE.match(run_id):
        raise ValueError(f"Invalid run id {run_id!r}.")
    return run_id
