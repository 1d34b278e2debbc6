"""``sb3-skip``: command line of the SkiP pipeline.

- ``collect``: record the offline dataset (scripted experts and random actions; a local Minari dataset);
- ``extract``: extract skills from it with trajectory feedback (SkiP's phase 1), into one checkpoint;
- ``refit-prior``: refit a checkpoint's skill prior on another dataset, its skills kept;
- ``train``: train an agent through RL Zoo (SkiP's prior-regularised SAC in skill space, or a baseline;
  on the true reward, or on one learned from a teacher's preferences or sparse labels);
- ``evaluate``: run a saved agent, print its success table, optionally write a video;
- ``label``: the labelling web app, where people answer what trainers ask;
- ``quickstart``: SkiP end to end on the microwave task with the embedded skills;
- ``benchmark``: the paper's grid of methods x tasks x seeds, resumable, with its report.

Each subcommand is one ``_add_<name>(subparsers)`` function that declares its arguments and sets
``func``, the function that runs it; :data:`COMMANDS` lists them. Library imports happen inside the
run functions, so ``--help`` stays fast and one phase's dependencies do not load for another.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Callable, Sequence

# Headless rendering unless the user chose a backend; it must be set before mujoco is imported
# (importing sb3_skip imports it).
os.environ.setdefault("MUJOCO_GL", "egl")

from sb3_skip import __version__  # noqa: E402
from sb3_skip.common.arguments import KeyValueDict, noise_std  # noqa: E402

#: Library errors caused by the user's input: printed as ``error: ...`` with exit code 2.
USER_ERRORS = (ValueError, FileExistsError, FileNotFoundError)
EXIT_USAGE = 2


def _non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


#: The noise settings a simulated preference teacher takes (``ScriptedPreferenceTeacher``'s; not imported
#: here to keep --help fast).
TEACHER_NOISE_KEYS = ("eps_mistake", "eps_skip", "eps_equal", "beta", "gamma")
#: Settings of the scripted teacher's rules that --teacher-kwargs also takes (rule 4: the approach rule).
TEACHER_RULE_KEYS = ("approach_tolerance",)


class _TeacherKwargs(argparse.Action):
    """``--teacher-kwargs eps_mistake:0.3 gamma:0.9``, as the zoo's ``--env-kwargs`` (numbers only)."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        kwargs = {}
        for item in values:
            key, sep, text = item.partition(":")
            if not sep or key not in TEACHER_NOISE_KEYS + TEACHER_RULE_KEYS:
                parser.error(
                    f"{option_string} takes KEY:VALUE pairs with KEY one of "
                    f"{', '.join(TEACHER_NOISE_KEYS + TEACHER_RULE_KEYS)}, got {item!r}"
                )
            try:
                kwargs[key] = float(text)
            except ValueError:
                parser.error(f"{option_string} {key} must be a number, got {text!r}")
        setattr(namespace, self.dest, kwargs)


def _add_teacher_kwargs(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    parser.add_argument(
        "--teacher-kwargs",
        nargs="+",
        action=_TeacherKwargs,
        default=None,
        metavar="KEY:VALUE",
        help="settings of a simulated teacher over its preset, e.g. eps_mistake:0.3: B-Pref's noise ("
        + ", ".join(TEACHER_NOISE_KEYS)
        + ") and approach_tolerance:0.02, the rule that prefers the gripper's approach to the next subtask's handle",
    )


# --------------------------------------------------------------------------------------------------
# collect
# --------------------------------------------------------------------------------------------------


def _add_collect(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "collect",
        help="record the noisy offline dataset (scripted experts + random actions) as a Minari dataset",
        description="Record scripted expert and uniform random kitchen episodes and write them as a local "
        "Minari dataset (load it with sb3_skip.data.dataset.load_offline_dataset or minari.load_dataset).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--expert", type=_non_negative_int, default=601, help="number of expert episodes")
    parser.add_argument("--random", type=_non_negative_int, default=601, help="number of random-action episodes")
    parser.add_argument(
        "--out",
        default="data/kitchen-noisy-v0",
        help="output folder; its name is the Minari dataset id and must look like name-v0",
    )
    parser.add_argument("--workers", type=_positive_int, default=2, help="parallel collection processes")
    parser.add_argument("--seed", type=int, default=0, help="base random seed")
    parser.add_argument(
        "--demo-noise",
        type=noise_std,
        default=argparse.SUPPRESS,  # the library's default (DEMO_ACTION_NOISE), not imported here
        metavar="STD",
        help="standard deviation of the Gaussian noise on the expert's actions, recorded in the dataset's "
        "metadata (default: 0.05, sb3_skip.data.collect.DEMO_ACTION_NOISE)",
    )
    parser.add_argument(
        "--ordering",
        choices=("uniform", "chained"),
        default="uniform",
        metavar="ORDER",  # the choices are in the help; spelt out here they would widen every option's column
        help="order of each demonstration's subtasks after the first: uniform, or chained, where each "
        "subtask's successor in the evaluation tasks is 5 times as likely as each other one "
        "(sb3_skip.experts.expert.CHAINED_SUCCESSOR_WEIGHTS)",
    )
    parser.add_argument(
        "--pace",
        choices=("steady", "brisk", "brisk-full-descent"),
        default="steady",
        metavar="PACE",
        help="how the expert goes from one subtask to the next: steady returns the arm to its rest posture "
        "before every subtask; brisk only before the doors (whose approaches need it), so chained subtasks fit "
        "the evaluation tasks' horizons, and with shorter knob descents; brisk-full-descent is brisk with the "
        "steady knob descents (sb3_skip.experts.motion.PACES)",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing dataset at --out")
    parser.set_defaults(func=_run_collect)


def _run_collect(args: argparse.Namespace) -> int:
    from sb3_skip.data.collect import collect_dataset
    from sb3_skip.data.dataset import read_metadata

    path = collect_dataset(
        n_expert=args.expert,
        n_random=args.random,
        out=args.out,
        workers=args.workers,
        seed=args.seed,
        overwrite=args.overwrite,
        ordering=args.ordering,
        pace=args.pace,
        **({"demo_noise": args.demo_noise} if "demo_noise" in args else {}),
    )
    metadata = read_metadata(path)
    counts = metadata.get("num_episodes_by_source", {})
    by_source = ", ".join(f"{count} {source}" for source, count in counts.items())
    print(f"wrote {path}: {metadata['total_episodes']} episodes ({by_source}), {metadata['total_steps']} steps")
    return 0


# --------------------------------------------------------------------------------------------------
# extract
# --------------------------------------------------------------------------------------------------


def _add_extract(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "extract",
        help="extract skills from the noisy dataset with trajectory feedback (SkiP phase 1)",
        description="Label a fraction of trajectories (simulated teacher or a label store), train the "
        "structured-vs-noisy classifier, then the skill model with each window weighted by it. Writes one "
        "checkpoint; state, labels and logs (CSV, TensorBoard) go to OUT.run/, and an interrupted run "
        "resumes when started again with the same settings.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    from sb3_skip.skills.config import (
        CLASSIFIER_INPUTS,
        DECODER_STATES,
        LR_SCHEDULES,
        POSTERIORS,
        SAMPLINGS,
        WEIGHTINGS,
        ExtractionConfig,
    )

    defaults = ExtractionConfig(dataset="", out="")
    parser.add_argument("--dataset", required=True, help="dataset folder or Minari id (from `sb3-skip collect`)")
    parser.add_argument("--out", default="skills.pt", help="skill checkpoint to write")
    parser.add_argument(
        "--weighting",
        choices=WEIGHTINGS,
        default=defaults.weighting,
        help="skip: classifier probability; exp: exp(p / T); none: no feedback (ablation)",
    )
    parser.add_argument("--temperature", type=float, default=defaults.temperature, help="T of --weighting exp")
    parser.add_argument(
        "--sampling",
        choices=SAMPLINGS,
        default=defaults.sampling,
        help="uniform: every trajectory alike; weighted: draw trajectories in proportion to "
        "their weight, importance-corrected (same objective, fuller batches)",
    )
    parser.add_argument(
        "--label-fraction", type=float, default=defaults.label_fraction, help="share of trajectories the simulated teacher labels"
    )
    parser.add_argument(
        "--teacher",
        choices=("simulated", "store"),
        default=defaults.teacher,
        help="simulated: label from the recorded source; store: use only labels already in --labels",
    )
    parser.add_argument("--labels", default=None, help="label store (SQLite); default OUT.run/labels.db")
    parser.add_argument("--expert-only", action="store_true", help="train on expert trajectories only (oracle skills)")
    parser.add_argument("--expert-dataset", default=None, help="another dataset (e.g. D4RL/kitchen/mixed-v2) added as experts")
    parser.add_argument(
        "--model",
        dest="kind",
        choices=("skills", "flat"),
        default=defaults.kind,
        help="skills: skill VAE + prior; flat: single-step behaviour prior (baseline)",
    )
    parser.add_argument("--decoder", choices=("closed_loop", "open_loop"), default=defaults.decoder)
    parser.add_argument(
        "--decoder-state",
        choices=DECODER_STATES,
        default=defaults.decoder_state,
        help="what the closed-loop decoder sees: joint positions (no velocities), or the full observation",
    )
    parser.add_argument(
        "--posterior",
        choices=POSTERIORS,
        default=defaults.posterior,
        help="the skill VAE's posterior network: SPiRL's LSTM, or an MLP on the flattened window",
    )
    parser.add_argument(
        "--prior-components",
        type=_positive_int,
        default=defaults.prior_components,
        help="the skill prior: 1 = one diagonal Gaussian (SPiRL's), K > 1 = a mixture of K Gaussians",
    )
    parser.add_argument(
        "--prior-dataset",
        default=None,
        help="another dataset the skill prior learns from, after the skills are trained and frozen (e.g. chained-order "
        "demonstrations, `sb3-skip collect --ordering chained`); default: --dataset",
    )
    parser.add_argument("--steps", type=_positive_int, default=defaults.steps, help="skill-model gradient steps")
    parser.add_argument("--classifier-steps", type=_positive_int, default=defaults.classifier_steps)
    parser.add_argument(
        "--classifier-input",
        choices=CLASSIFIER_INPUTS,
        default=defaults.classifier_input,
        help="what the classifier sees of a window: its actions, or states and actions (the paper's)",
    )
    parser.add_argument("--batch-size", type=_positive_int, default=defaults.batch_size)
    parser.add_argument(
        "--lr-schedule",
        choices=LR_SCHEDULES,
        default=defaults.lr_schedule,
        help="skill-model learning rate: constant, or cosine decay to 0 at --steps",
    )
    parser.add_argument("--beta", type=float, default=defaults.beta, help="KL weight of the skill VAE")
    parser.add_argument("--hidden", type=_positive_int, default=defaults.hidden, help="width of the skill model's hidden layers")
    parser.add_argument("--seed", type=int, default=defaults.seed)
    parser.set_defaults(func=_run_extract)


def _run_extract(args: argparse.Namespace) -> int:
    from sb3_skip.skills.config import ExtractionConfig
    from sb3_skip.skills.extraction import extract_skills

    config = ExtractionConfig(
        dataset=args.dataset,
        out=args.out,
        weighting=args.weighting,
        temperature=args.temperature,
        sampling=args.sampling,
        label_fraction=args.label_fraction,
        teacher=args.teacher,
        labels=args.labels,
        expert_only=args.expert_only,
        expert_dataset=args.expert_dataset,
        kind=args.kind,
        decoder=args.decoder,
        decoder_state=args.decoder_state,
        posterior=args.posterior,
        prior_components=args.prior_components,
        prior_dataset=args.prior_dataset,
        steps=args.steps,
        classifier_steps=args.classifier_steps,
        classifier_input=args.classifier_input,
        batch_size=args.batch_size,
        beta=args.beta,
        hidden=args.hidden,
        lr_schedule=args.lr_schedule,
        seed=args.seed,
    )
    checkpoint = extract_skills(config)
    metrics = checkpoint.info["metrics"]
    accuracy = metrics.get("classifier_accuracy_unlabelled")
    labels = metrics.get("labels", {})
    summary = f"wrote {args.out}"
    if labels:
        summary += f": {labels.get('structured', 0) + labels.get('noisy', 0)} labels"
    if accuracy is not None:
        summary += f", classifier accuracy on unlabelled trajectories {accuracy:.1%}"
    print(summary)
    return 0


# --------------------------------------------------------------------------------------------------
# refit-prior
# --------------------------------------------------------------------------------------------------


def _add_refit_prior(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "refit-prior",
        help="refit a skill checkpoint's prior on another dataset, its skills kept",
        description="Keep a checkpoint's skills (posterior, decoder, normaliser, classifier: checked equal) and "
        "fit a new skill prior of the same kind on another dataset's windows, encoded by the frozen posterior "
        "and weighted by the checkpoint's own classifier (no new labels). The prior then learns which skill "
        "comes next from that data, e.g. one whose subtask order chains the evaluation tasks "
        "(`sb3-skip collect --ordering chained`). Logs and the resumable state go to OUT.run/prior-refit/; "
        "`sb3-skip extract --prior-dataset` does the same as its last phase.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    from sb3_skip.skills.prior_refit import PriorRefitConfig

    defaults = PriorRefitConfig(skills="", dataset="", out="-")
    parser.add_argument("--skills", required=True, help="skill checkpoint whose skills are kept (from `sb3-skip extract`)")
    parser.add_argument("--dataset", required=True, help="dataset folder or Minari id the new prior learns from")
    parser.add_argument("--out", required=True, help="skill checkpoint to write")
    parser.add_argument("--steps", type=int, default=defaults.steps, help="gradient steps of the prior")
    parser.add_argument("--batch-size", type=int, default=defaults.batch_size)
    parser.add_argument("--lr", type=float, default=defaults.lr, help="RAdam's learning rate, decayed to 0 along a cosine")
    parser.add_argument("--seed", type=int, default=defaults.seed)
    parser.set_defaults(func=_run_refit_prior)


def _run_refit_prior(args: argparse.Namespace) -> int:
    from sb3_skip.skills.prior_refit import PriorRefitConfig, refit_prior

    config = PriorRefitConfig(
        skills=args.skills,
        dataset=args.dataset,
        out=args.out,
        steps=args.steps,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
    )
    checkpoint = refit_prior(config)
    refit = checkpoint.info["prior_refit"]
    accuracy = refit["classifier_accuracy"]
    print(
        f"wrote {args.out}: the skills of {args.skills}, the prior refitted on {refit['episodes']} trajectories "
        f"({args.steps} steps); prior divergence {checkpoint.prior_divergence:.2f} nats"
        + ("" if accuracy is None else f"; the classifier on them {accuracy:.1%}")
    )
    return 0


# --------------------------------------------------------------------------------------------------
# train
# --------------------------------------------------------------------------------------------------


def _add_train(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "train",
        help="train an agent in skill space through RL Zoo (sac = SkiP's prior-regularised SAC)",
        description="Run RL Zoo's trainer on a kitchen task with the packaged hyperparameters "
        "(sb3_skip/zoo_configs). Arguments not listed here go to rl_zoo3.train unchanged "
        "(-n STEPS, -f LOG_FOLDER, --seed S, -params k:v, --eval-freq, -optimize, ...).",
    )
    parser.add_argument(
        "--algo",
        default="sac",
        help="sac (prior-regularised SAC), tqc, td3 or ppo in skill space; the action-space baselines: "
        "flat_sac (SAC regularised toward a flat behaviour prior, --skills FLAT.pt) and atomic_sac "
        "(SB3 SAC, actor pre-trained by behaviour cloning with --bc-dataset)",
    )
    parser.add_argument("--env", required=True, help="a kitchen task id, e.g. KitchenMicrowave-v0")
    parser.add_argument(
        "--skills",
        default=None,
        help="skill checkpoint; default: the embedded SkiP skills; for "
        "flat_sac the flat behaviour prior of `sb3-skip extract --model flat --expert-only --weighting none` (required)",
    )
    parser.add_argument(
        "--reward",
        choices=("true", "preferences", "sparse"),
        default="true",
        help="true: the task's reward; preferences: a reward learned from a teacher's preferences "
        "over skill segments (SkiP); sparse: the paper's ablation, a learned sparse subtask-completion "
        "reward from the same number of labels on single states; hyperparameters in "
        "zoo_configs/preferences.yml (its sparse_reward block for sparse)",
    )
    bc = parser.add_argument_group("behaviour-cloning pre-training (atomic_sac)")
    bc.add_argument(
        "--bc-dataset", default=None, help="dataset folder or Minari id whose expert transitions the actor is fitted to before RL"
    )
    bc.add_argument(
        "--bc-steps",
        type=_non_negative_int,
        default=None,
        help="pre-training gradient steps (default: atomic_sac.yml's, 10000; 0 = none)",
    )
    prefs = parser.add_argument_group("with --reward preferences (and, where noted, --reward sparse)")
    prefs.add_argument(
        "--teacher",
        choices=PREFERENCE_TEACHERS,
        default=None,
        help="scripted (= oracle) or a B-Pref noisy variant, or human (answers from the preference "
        "store, e.g. a labelling app); default scripted; sparse: scripted (= oracle) only",
    )
    _add_teacher_kwargs(prefs)
    prefs.add_argument(
        "--label-budget",
        type=_positive_int,
        default=None,
        help="total queries (default: preferences.yml's, 1000; m 150, k and mk 200; sparse: queried states)",
    )
    prefs.add_argument(
        "--query-batch",
        type=_positive_int,
        default=None,
        help="queries per session (default: preferences.yml's, 128; m 30, k and mk 40; also sparse)",
    )
    prefs.add_argument(
        "--session-every",
        type=_positive_int,
        default=None,
        help="agent steps between query sessions: skill steps (default 3333), env steps for "
        "atomic_sac and flat_sac (default 33330)",
    )
    prefs.add_argument(
        "--sampling", choices=("uniform", "disagreement", "entropy"), default=None, help="query selection (default disagreement)"
    )
    prefs.add_argument(
        "--first-session",
        type=_non_negative_int,
        default=None,
        help="agent steps before the first query session (default: the algorithm's learning_starts; also sparse)",
    )
    prefs.add_argument(
        "--pseudo-labels",
        type=float,
        default=None,
        metavar="THRESHOLD",
        help="SURF's pseudo-labels: also train on each member's own labels of unlabelled pairs where it is at least "
        "this confident, in [0.5, 1), e.g. 0.99 (default: none)",
    )
    prefs.add_argument(
        "--crop",
        type=_non_negative_int,
        default=None,
        help="SURF's temporal cropping: cut up to this many skill transitions from each segment in training (default 0)",
    )
    prefs.add_argument(
        "--exploration-bonus",
        type=float,
        default=None,
        metavar="BETA0",
        help="RUNE's exploration bonus: rewards add BETA0, decayed, times the reward ensemble's disagreement, "
        "e.g. 0.05 (default 0: none)",
    )
    prefs.add_argument(
        "--hybrid-replay",
        type=float,
        default=None,
        metavar="SHARE",
        help="QPA's hybrid experience replay: this share of each RL batch from the most recent transitions, "
        "e.g. 0.5 (default 0: none)",
    )
    prefs.add_argument(
        "--query-pool",
        type=_positive_int,
        default=None,
        metavar="EPISODES",
        help="the most recent episodes queries are drawn from (default 100; QPA: 10; also sparse)",
    )
    prefs.add_argument(
        "--min-answers",
        type=_positive_int,
        default=None,
        help="with a teacher that answers later (human): wait at the first session until this many "
        "answers are in (default: never wait)",
    )
    prefs.add_argument(
        "--answer-wait-timeout", type=float, default=None, help="seconds --min-answers waits at most (default: no limit)"
    )
    prefs.add_argument(
        "--preference-dir",
        default=None,
        help="labels, reward model, store and resumable state; default "
        "LOG_FOLDER/preferences/ALGO_ENV[_seedS] (sparse: LOG_FOLDER/sparse_reward/...); an existing "
        "state there is resumed",
    )
    parser.set_defaults(func=_run_train, passthrough=True)


#: ``--teacher`` choices (sb3_skip.preferences.teachers.TEACHER_NAMES; not imported here to keep --help fast).
PREFERENCE_TEACHERS = ("scripted", "oracle", "mistake", "noisy", "skip", "myopic", "equal", "human")


def _run_train(args: argparse.Namespace) -> int:
    from sb3_skip.zoo.train import train

    options = {
        "teacher": args.teacher,
        "teacher_kwargs": args.teacher_kwargs,
        "label_budget": args.label_budget,
        "query_batch": args.query_batch,
        "session_every": args.session_every,
        "sampling": args.sampling,
        "first_session": args.first_session,
        "pseudo_label_threshold": args.pseudo_labels,
        "crop": args.crop,
        "exploration_bonus": args.exploration_bonus,
        "hybrid_replay_share": args.hybrid_replay,
        "max_episodes": args.query_pool,
        "min_answers": args.min_answers,
        "answer_wait_timeout": args.answer_wait_timeout,
        "state_dir": args.preference_dir,
    }
    given = [name for name, value in options.items() if value is not None]
    only_preferences = [
        name
        for name in given
        if name
        in (
            "teacher_kwargs",
            "sampling",
            "pseudo_label_threshold",
            "crop",
            "exploration_bonus",
            "hybrid_replay_share",
            "min_answers",
            "answer_wait_timeout",
        )
    ]
    bc = {"dataset": args.bc_dataset, "gradient_steps": args.bc_steps}
    if args.reward == "true" and given or args.reward == "sparse" and only_preferences:
        names = given if args.reward == "true" else only_preferences
        flag_names = {
            "state_dir": "preference-dir",
            "pseudo_label_threshold": "pseudo-labels",
            "hybrid_replay_share": "hybrid-replay",
            "max_episodes": "query-pool",
        }
        flags = ", ".join("--" + flag_names.get(n, n.replace("_", "-")) for n in names)
        raise ValueError(f"{flags} apply only with --reward preferences" + (" or sparse." if args.reward == "true" else "."))
    if args.reward == "true":
        train(args.algo, args.env, args.skills, args.extra, bc=bc)
    else:
        train(
            args.algo,
            args.env,
            args.skills,
            args.extra,
            reward=args.reward,
            preferences={k: v for k, v in options.items() if v is not None},
            bc=bc,
        )
    return 0


# --------------------------------------------------------------------------------------------------
# evaluate
# --------------------------------------------------------------------------------------------------


def _add_evaluate(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "evaluate",
        help="run a saved agent for N episodes, print the success table, optionally write a video",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--model", required=True, help="saved agent (.zip), e.g. logs/sac/KitchenMicrowave-v0_1/KitchenMicrowave-v0.zip"
    )
    parser.add_argument("--env", required=True, help="the kitchen task id it was trained on")
    parser.add_argument(
        "--algo", default=None, help="zoo algorithm name it was trained with (default: read from the zoo run folder or the zip)"
    )
    parser.add_argument("--skills", default=None, help="skill checkpoint; default: the one in the run's config.yml")
    parser.add_argument(
        "--env-kwargs",
        type=str,
        nargs="+",
        action=KeyValueDict,
        default=None,
        help="the env's keyword arguments as RL Zoo takes them (e.g. \"subtasks:['light switch']\"); "
        "default: the ones the run trained with (its args.yml)",
    )
    parser.add_argument("--episodes", type=_positive_int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--deterministic", action="store_true", help="use the policy's mean action")
    parser.add_argument("--video", default=None, help="also write an MP4 of the first episode here")
    parser.add_argument("--json", default=None, help="also write the result here: per-episode subtasks, successes, returns")
    parser.set_defaults(func=_run_evaluate)


def _run_evaluate(args: argparse.Namespace) -> int:
    from sb3_skip.zoo.evaluation import (
        env_kwargs_from_run,
        evaluate,
        load_agent,
        make_eval_env,
        scored_subtasks,
        skills_from_run,
        task_name,
        write_video,
    )

    model = load_agent(args.model, args.algo)
    skill_space, skills = skills_from_run(args.model)
    # The task is the run's own (a KitchenTask-v0 with its subtask list) unless --env-kwargs says otherwise.
    env_kwargs = env_kwargs_from_run(args.model) if args.env_kwargs is None else args.env_kwargs
    env, _ = make_eval_env(args.env, skill_space, args.skills or skills, env_kwargs=env_kwargs)
    subtasks = scored_subtasks(env)
    print(f"scoring {args.env} on the subtasks, in order: {', '.join(subtasks)}")
    result = evaluate(model, env, args.episodes, seed=args.seed, deterministic=args.deterministic)
    print(result.table(task_name(args.env, subtasks)))
    if args.json:
        info = {"model": str(args.model), "env_id": args.env, "subtasks_scored": list(subtasks), "seed": args.seed}
        print(f"wrote {result.write_json(args.json, deterministic=args.deterministic, **info)}")
    if args.video:
        env, recorder = make_eval_env(args.env, skill_space, args.skills or skills, render=True, env_kwargs=env_kwargs)
        evaluate(model, env, 1, seed=args.seed, deterministic=args.deterministic)
        env.close()  # free the EGL context now, not during interpreter shutdown
        print(f"wrote {write_video(recorder.frames, args.video)} ({len(recorder.frames)} frames)")
    return 0


# --------------------------------------------------------------------------------------------------
# label
# --------------------------------------------------------------------------------------------------


def _add_label(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "label",
        help="the labelling web app: people answer preference queries and label trajectories",
        description="Serve a local web app that shows what trainers asked for in a store (preference queries of "
        "`sb3-skip train --reward preferences --teacher human`, trajectory requests of --request-trajectories) as "
        "clips rendered headless, and stores each answer with its annotator. Loopback by default; any other "
        "--host requires the access token. With --export or --request-trajectories it does that and exits.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--store",
        required=True,
        help="SQLite store: the trainer's PREFERENCE_DIR/preferences.db, an extraction labels.db, or both in one",
    )
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on")
    parser.add_argument("--port", type=_positive_int, default=8000)
    parser.add_argument("--token", default=None, help="access token (default $SB3_SKIP_LABEL_TOKEN or a fresh one)")
    parser.add_argument("--clip-dir", default=None, help="clip cache folder (default STORE.clips)")
    parser.add_argument("--clip-size", type=_positive_int, default=256, help="clip width and height in pixels (even)")
    parser.add_argument("--fps", type=_positive_int, default=12, help="clip frames per second (the kitchen runs at 12.5 Hz)")
    parser.add_argument("--trajectory-stride", type=_positive_int, default=2, help="render every n-th state of a trajectory")
    parser.add_argument("--instructions", default=None, help='JSON file {"TASK": "instruction text", "trajectories": "..."}')
    parser.add_argument("--no-render", action="store_true", help="do not run the clip worker")
    parser.add_argument(
        "--export",
        default=None,
        metavar="FILE",
        help="write the labels to FILE (.csv: one --kind; .json: both kinds unless --kind) and exit",
    )
    parser.add_argument("--kind", choices=("preferences", "trajectories"), default=None, help="what --export writes")
    parser.add_argument(
        "--request-trajectories",
        default=None,
        metavar="DATASET",
        help="request labels for --label-fraction of DATASET's trajectories (for `sb3-skip extract "
        "--teacher store --labels STORE`) and exit",
    )
    parser.add_argument("--label-fraction", type=float, default=0.1, help="share of trajectories --request-trajectories asks for")
    parser.add_argument("--seed", type=int, default=0, help="which trajectories --request-trajectories draws")
    parser.set_defaults(func=_run_label)


def _run_label(args: argparse.Namespace) -> int:
    from pathlib import Path

    if Path(args.store).is_dir():
        raise ValueError(
            f"--store {args.store} is a folder; give the SQLite file in it, e.g. "
            f"{Path(args.store) / 'preferences.db'} (a trainer's) or {Path(args.store) / 'labels.db'} (an extraction's)."
        )
    if args.export:
        from sb3_skip.labelling.export import export_labels

        counts = export_labels(args.store, args.export, kind=args.kind)
        print(f"wrote {args.export}: " + ", ".join(f"{n} {kind}" for kind, n in counts.items()))
        return 0
    if args.request_trajectories:
        from sb3_skip.data.dataset import load_offline_dataset
        from sb3_skip.feedback.labels import TrajectoryLabelStore
        from sb3_skip.labelling.requests import request_trajectories

        dataset = load_offline_dataset(args.request_trajectories)
        store = TrajectoryLabelStore(args.store)
        ids = request_trajectories(dataset, store, args.label_fraction, seed=args.seed, dataset_name=args.request_trajectories)
        counts = store.request_counts()
        print(
            f"requested {len(ids)} new trajectory labels in {args.store} ({counts['requested']} requested, "
            f"{counts['labelled']} labelled); label them with `sb3-skip label --store {args.store}`"
        )
        return 0
    from sb3_skip.labelling.clips import ClipSettings
    from sb3_skip.labelling.server import serve

    settings = ClipSettings(width=args.clip_size, height=args.clip_size, fps=args.fps, trajectory_stride=args.trajectory_stride)
    serve(
        args.store,
        host=args.host,
        port=args.port,
        token=args.token,
        clip_dir=args.clip_dir,
        settings=settings,
        instructions=args.instructions,
        render=not args.no_render,
    )
    return 0


# --------------------------------------------------------------------------------------------------
# quickstart
# --------------------------------------------------------------------------------------------------

#: The quickstart's run: SkiP on the microwave task, sized for about 15 minutes on 2 cores. The
#: schedule follows the size: prior warm-up for the first quarter, then a query session every eighth.
QUICKSTART = {"env": "KitchenMicrowave-v0", "agent_steps": 8000, "label_budget": 150}


def _add_quickstart(subparsers: argparse._SubParsersAction) -> None:
    q = QUICKSTART
    parser = subparsers.add_parser(
        "quickstart",
        help="SkiP end to end: the embedded skills + preferences from the scripted teacher on the microwave task",
        description="Train SkiP's prior-regularised SAC in the embedded default skill space (or that of --skills) on "
        "KitchenMicrowave-v0 with a reward learned from a simulated teacher's preferences (no true reward reaches the "
        "agent) through RL Zoo; then print the labels used and a success table of the final agent.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("-f", "--log-folder", default="logs/quickstart", help="the zoo's log folder")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--skills", default=None, help="skill checkpoint to run instead of the embedded default skills")
    parser.add_argument("--teacher", choices=PREFERENCE_TEACHERS[:-1], default="scripted", help="simulated teacher")
    _add_teacher_kwargs(parser)
    parser.add_argument(
        "-n", "--agent-steps", type=_positive_int, default=q["agent_steps"], help="skills executed in training (x10 env steps)"
    )
    parser.add_argument("--label-budget", type=_positive_int, default=q["label_budget"], help="preference labels at most")
    parser.add_argument("--eval-episodes", type=_positive_int, default=10, help="episodes per evaluation in training")
    parser.add_argument("--episodes", type=_positive_int, default=20, help="evaluation episodes at the end")
    parser.set_defaults(func=_run_quickstart)


def _run_quickstart(args: argparse.Namespace) -> int:
    from pathlib import Path

    from rl_zoo3.utils import get_latest_run_id

    from sb3_skip.feedback.preference_store import PreferenceStore
    from sb3_skip.zoo.evaluation import evaluate, load_agent, make_eval_env
    from sb3_skip.zoo.train import default_state_dir, train

    env_id, n = QUICKSTART["env"], args.agent_steps
    if n < 16:
        raise ValueError(f"--agent-steps must be at least 16 (warm-up, then query sessions), got {n}.")
    zoo_args = [
        "-n",
        str(n),
        "-f",
        args.log_folder,
        "--seed",
        str(args.seed),
        "--eval-freq",
        str(n // 8),
        "--eval-episodes",
        str(args.eval_episodes),
        "--num-threads",
        "1",
        "-params",
        f"learning_starts:{n // 4}",
    ]
    preferences = {
        "teacher": args.teacher,
        "teacher_kwargs": args.teacher_kwargs,
        "label_budget": args.label_budget,
        "session_every": n // 8,
        "query_batch": max(1, args.label_budget // 7),
    }
    train("sac", env_id, args.skills, zoo_args, reward="preferences", preferences=preferences)
    run = get_latest_run_id(str(Path(args.log_folder, "sac")), env_id)
    model_path = Path(args.log_folder, "sac", f"{env_id}_{run}", f"{env_id}.zip")
    store = default_state_dir(args.log_folder, "sac", env_id, args.seed) / "preferences.db"
    labels = PreferenceStore(store).counts()["answered"]
    env, _ = make_eval_env(env_id, True, args.skills)
    result = evaluate(load_agent(model_path), env, args.episodes, seed=args.seed + 1000, deterministic=True)
    noise = "".join(f", {k} {v:g}" for k, v in (args.teacher_kwargs or {}).items())
    skills = args.skills or "the embedded default"
    print(f"\nSkiP quickstart: {labels} labels from the {args.teacher} teacher{noise}; skills {skills}; final agent {model_path}")
    print("Deterministic policy, true task reward (which the agent never saw):")
    print(result.table("m"))
    return 0


# --------------------------------------------------------------------------------------------------
# benchmark
# --------------------------------------------------------------------------------------------------


def _add_benchmark(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "benchmark",
        help="the paper's grid of methods x tasks x seeds (resumable), learning curves and docs/results.md",
        description="Run every run of a profile through `sb3-skip train` (each its own process), skipping runs "
        "already finished in --out; a killed run restarts from scratch, and a finished run asked for with more "
        "--env-steps goes on from its final model and replay buffer (made with --train-args=--save-replay-buffer). "
        "Then write results.csv, summary.csv, curves.csv, curves.png and results.md (and --docs).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--profile",
        choices=("quick", "suite", "labels", "paper"),
        default="quick",
        help="quick: m and k, SkiP / SkiP without extraction feedback / oracle, one seed, about an "
        "hour on 2 cores; suite: SkiP on the six tasks x 3 seeds at 300k env steps with the true reward "
        "beside it, final models evaluated (the arbiter of the shipped defaults); labels: the label curve, "
        "SkiP with and without SURF at 50-400 labels on m, k and mk, 3 seeds at 200k; paper: every method and "
        "task, 3 seeds, the paper's budget",
    )
    parser.add_argument("--out", default="results", help="results store (resumed if it exists)")
    parser.add_argument("--workers", type=_positive_int, default=2, help="runs at once on this machine")
    parser.add_argument(
        "--ray-address",
        default=None,
        help="run on this Ray cluster (pip install 'sb3-skip[ray]'), one run per Ray task; --out "
        "must be on storage every node sees",
    )
    parser.add_argument(
        "--skills-dir",
        default=None,
        help="folder with skills-{skip,none,oracle,flat}.pt (missing ones are extracted from "
        "--dataset); default OUT/skills; without --dataset skip = the embedded default",
    )
    parser.add_argument("--dataset", default=None, help="offline dataset (collected there if missing)")
    parser.add_argument("--methods", nargs="+", default=None, help="only these methods")
    parser.add_argument("--tasks", nargs="+", default=None, help="only these task codes (m k mk kb mkb kbc)")
    parser.add_argument("--seeds", nargs="+", type=int, default=None, help="other seeds")
    parser.add_argument(
        "--env-steps",
        type=_positive_int,
        default=None,
        help="another budget per run (env steps); more than a finished run's continues it",
    )
    parser.add_argument(
        "--train-args",
        type=shlex.split,
        default=None,
        help='further `sb3-skip train` arguments of every run, one quoted string (e.g. "-params '
        'time_limits_as_terminals:True"; a single flag with an "=": --train-args=--save-replay-buffer): a '
        "candidate default measured on the grid; use another --out for each",
    )
    parser.add_argument(
        "--label-budget",
        type=_positive_int,
        default=None,
        help="execution labels of every preference run without a budget of its own, instead of the profile's "
        "(suite: each task's shipped budget, preferences.yml); e.g. 1000 with --query-batch 128 for a store "
        "made before a task's shipped budget changed",
    )
    parser.add_argument(
        "--query-batch", type=_positive_int, default=None, help="queries per session of those runs, instead of the profile's"
    )
    parser.add_argument("--docs", default=None, help="also write the results markdown here, e.g. docs/results.md")
    parser.add_argument("--report-only", action="store_true", help="only rewrite the report from finished runs")
    parser.set_defaults(func=_run_benchmark)


def _run_benchmark(args: argparse.Namespace) -> int:
    from sb3_skip.benchmark import run_benchmark

    path = run_benchmark(
        args.profile,
        args.out,
        workers=args.workers,
        ray_address=args.ray_address,
        skills_dir=args.skills_dir,
        dataset=args.dataset,
        methods=args.methods,
        tasks=args.tasks,
        seeds=args.seeds,
        env_steps=args.env_steps,
        train_args=args.train_args,
        label_budget=args.label_budget,
        query_batch=args.query_batch,
        docs=args.docs,
        report_only=args.report_only,
    )
    print(f"wrote {path}")
    return 0


# --------------------------------------------------------------------------------------------------
# Entry point
# --------------------------------------------------------------------------------------------------

#: Functions that register one subcommand each, in the order ``--help`` lists them.
COMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    _add_collect,
    _add_extract,
    _add_refit_prior,
    _add_train,
    _add_evaluate,
    _add_label,
    _add_quickstart,
    _add_benchmark,
)


def build_parser() -> argparse.ArgumentParser:
    """The ``sb3-skip`` argument parser with every subcommand of :data:`COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="sb3-skip",
        description="Skill Preferences (SkiP, CoRL 2021) on Stable-Baselines3: the Franka kitchen pipeline.",
    )
    parser.add_argument("--version", action="version", version=f"sb3-skip {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add_command in COMMANDS:
        add_command(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``sb3-skip``.

    :param argv: arguments without the program name; ``sys.argv[1:]`` when None
    :return: the exit code (0 on success, 2 on a usage or input error)
    """
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "passthrough", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.extra = extra
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return args.func(args)
    except USER_ERRORS as error:
        # The message says what is wrong and what to do; a traceback would only bury it.
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
