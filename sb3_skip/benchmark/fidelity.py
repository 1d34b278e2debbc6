"""The skill-fidelity benchmark's measurements: do the extracted skills do what the demonstrations did?

Measurements of a skill checkpoint, each on the thing itself rather than on a loss (the benchmark
scripts and the tests use them; nothing in extraction or training does):

- **posterior replay**: a fresh scripted demonstration of one subtask is cut into H-step windows;
  from the demonstration's start state the closed-loop decoder executes each window's posterior
  mean in turn (exactly what :class:`~sb3_skip.skills.execution.SkillDecoder` does in the skill
  env). Does the replay complete the subtask the demonstration completed?
- **one-skill fidelity**: from each window's recorded start state (the simulator state is
  restored), execute that window's posterior mean for H steps (or, with ``refine_steps``, the mean
  refined on the window's own objective: :mod:`sb3_skip.skills.inference`); how far is the end effector from
  where the demonstration's was at the window's end, and how far apart are the gripper openings?
  Errors do not compound across skills here, so this isolates one skill's precision.
- **the expert's noise floor** (a reference, not a property of the skills): from each window's
  recorded start, execute the expert's own noise-free commands of that window; how far is the end
  effector from where the noisy demonstration's was? A skill that reproduced the expert's
  intention exactly but not the draw of its action noise would be this far off.
- **prior rollouts**: episodes of a kitchen task in which skills sampled from the learned prior
  are executed (no RL); which of the task's subtasks get done, in the task's order and in any order.
- **chained replay**: the tasks chain subtasks, and a task's second subtask starts where its first
  ended (the arm there, the first's object moved), not from the kitchen's start state. Fresh
  demonstrations of two subtasks in order are replayed from the start state (are both done?) and
  from the recorded state just after the first is done (is the second done?). If the second part
  replays, the skills can do it from there, and what a task lacks is the prior or RL choosing them.
  Replayed from every window boundary between the two completions in turn (:func:`second_part_replays`),
  it shows how far ahead of the second subtask the replay can start and still do it: how fast
  the skills' errors compound over the path between the two.

Demonstrations are made fresh with seeds that no dataset collection uses (see
:func:`fidelity_seeds`), with the dataset's action noise and at its expert's pace.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
import torch as th

from sb3_skip.data.collect import DEMO_ACTION_NOISE
from sb3_skip.envs.episode import EpisodeRecord
from sb3_skip.envs.kitchen import SUBTASKS, TASKS, KitchenTaskEnv, subtasks_done, validate_subtasks
from sb3_skip.skills.execution import SkillDecoder, rollout_prior_skills
from sb3_skip.skills.inference import refined_posterior_means

#: Base of the fidelity demonstrations' seeds. Collection seeds are 32-bit hashes of
#: ``(collection seed, kind, index, attempt)``; these are small consecutive integers, one block of
#: 10,000 per subtask, so a clash with a dataset's seed is checked (:func:`check_seeds_unused`), not assumed.
FIDELITY_SEED_BASE = 1_000_000
#: Finger joints of the simulator's qpos: the gripper opening is their sum (metres).
FINGER_QPOS = (7, 8)


def fidelity_seeds(subtask: str, count: int) -> list[int]:
    """Candidate seeds of a subtask's fidelity demonstrations (more than ``count``: some may fail)."""
    base = FIDELITY_SEED_BASE + 10_000 * SUBTASKS.index(subtask)
    return list(range(base, base + 4 * count))


def check_seeds_unused(seeds: Sequence[int], dataset_seeds: Sequence[int]) -> None:
    """Raise if any fidelity seed generated an episode of the training dataset."""
    clash = sorted(set(int(s) for s in seeds) & set(int(s) for s in dataset_seeds))
    if clash:
        raise ValueError(
            f"Fidelity demonstration seeds {clash[:5]} are in the training dataset; "
            "change FIDELITY_SEED_BASE so held-out demonstrations stay held out."
        )


def _completed_demonstrations(
    env: KitchenTaskEnv, subtask: str, count: int, action_noise: float, skip: int = 0, pace: str = "steady"
) -> list[tuple[EpisodeRecord, np.ndarray]]:
    """The fidelity-seed demonstrations that complete ``subtask``, the ``skip + 1``-th to the
    ``skip + count``-th, each with the expert's noise-free commands (see
    :func:`~sb3_skip.experts.rollout_expert`), at the expert's ``pace``."""
    from sb3_skip.experts import rollout_expert

    if skip < 0:
        raise ValueError(f"skip must be >= 0 (demonstrations to leave out), got {skip}.")
    demos, wanted = [], skip + count
    for seed in fidelity_seeds(subtask, wanted):
        demo, clean = rollout_expert(env, [subtask], seed, action_noise=action_noise, return_clean_actions=True, pace=pace)
        if subtask in demo.subtasks_completed:
            demos.append((demo, clean))
        if len(demos) == wanted:
            return demos[skip:]
    raise RuntimeError(f"The scripted expert completed {subtask} in only {len(demos)} of {4 * wanted} tries.")


def fresh_demonstrations(
    env: KitchenTaskEnv,
    subtask: str,
    count: int,
    action_noise: float = DEMO_ACTION_NOISE,
    skip: int = 0,
    pace: str = "steady",
) -> list[EpisodeRecord]:
    """``count`` scripted demonstrations of ``subtask`` from the kitchen's start state that complete it.

    :param env: a kitchen env (any task; the demonstration sets its own subtask)
    :param subtask: one of the seven subtasks
    :param count: how many completed demonstrations to return
    :param action_noise: the dataset's action noise
    :param skip: leave out the first ``skip`` (e.g. those a checkpoint was chosen on), so that
        ``skip=20, count=80`` are the 21st to 100th of ``count=100``
    :param pace: the expert's pace (:data:`~sb3_skip.experts.motion.PACES`): the dataset's, so that the
        demonstrations move as the skills' training data did (the paces differ in the knob descents)
    """
    return [demo for demo, _ in _completed_demonstrations(env, subtask, count, action_noise, skip, pace)]


def noise_floor_errors(
    env: KitchenTaskEnv,
    subtask: str,
    count: int,
    horizon: int = 10,
    action_noise: float = DEMO_ACTION_NOISE,
    skip: int = 0,
    pace: str = "steady",
) -> list[np.ndarray]:
    """End-effector errors (metres) of the expert's noise-free commands: per demonstration, one per
    full window.

    The demonstrations are those of :func:`fresh_demonstrations` (same seeds, ``skip`` and ``pace``, so the same episodes);
    from each window's recorded start the expert's actions before the noise are executed open loop
    and the end effector is compared with the demonstration's at the window's end.
    """
    errors = []
    for demo, clean in _completed_demonstrations(env, subtask, count, action_noise, skip, pace):
        per_window = []
        for start in full_windows(demo, horizon):
            _restore(env, demo, start)
            for action in clean[start : start + horizon]:
                env.step(action)
            per_window.append(_end_effector_error(env, demo, start + horizon))
        errors.append(np.asarray(per_window))
    return errors


def median_interval(
    errors_by_demo: Sequence[np.ndarray], level: float = 0.9, resamples: int = 2_000, seed: int = 0
) -> tuple[float, float]:
    """Bootstrap interval of the median window error, resampling whole demonstrations.

    Windows of one demonstration are not independent draws (they share its style and its noise), so
    the demonstrations are what is resampled. The interval says how far a median measured on this
    many demonstrations may be from the one on many more.

    :param errors_by_demo: each demonstration's window errors
    :param level: coverage of the interval (0.9: the 5th to the 95th percentile of the resampled medians)
    :param resamples: bootstrap resamples
    :param seed: seed of the resampling
    """
    if not errors_by_demo or not 0 < level < 1:
        raise ValueError(f"Need at least one demonstration and 0 < level < 1, got {len(errors_by_demo)} and {level}.")
    rng = np.random.default_rng(seed)
    n = len(errors_by_demo)
    medians = [np.median(np.concatenate([errors_by_demo[i] for i in rng.integers(0, n, size=n)])) for _ in range(resamples)]
    low, high = np.quantile(medians, [(1 - level) / 2, (1 + level) / 2])
    return float(low), float(high)


def replay_windows(demo: EpisodeRecord, horizon: int) -> list[int]:
    """Start steps of the windows a posterior replay executes: they tile the demonstration, the last
    one aligned with its end."""
    steps = len(demo.actions)
    if steps < horizon:
        raise ValueError(f"A demonstration of {steps} steps is shorter than one skill ({horizon} steps).")
    starts = list(range(0, steps - horizon + 1, horizon))
    if starts[-1] + horizon < steps:
        starts.append(steps - horizon)
    return starts


def demo_windows(demo: EpisodeRecord, starts: Sequence[int], horizon: int) -> tuple[th.Tensor, th.Tensor]:
    """The (unnormalised) states (n, H + 1, obs) and actions (n, H, act) of the windows at ``starts``."""
    states = th.as_tensor(np.stack([demo.observations[s : s + horizon + 1] for s in starts]), dtype=th.float32)
    actions = th.as_tensor(np.stack([demo.actions[s : s + horizon] for s in starts]), dtype=th.float32)
    return states, actions


def posterior_means(decoder: SkillDecoder, demo: EpisodeRecord, starts: Sequence[int], refine_steps: int = 0) -> np.ndarray:
    """The posterior mean z of the demonstration's windows that start at ``starts``, shape (n, latent).

    ``refine_steps`` > 0: the means refined by that many gradient steps on each window's own
    objective, inside the skill box (:func:`~sb3_skip.skills.inference.refined_posterior_means`).
    """
    checkpoint = decoder.checkpoint
    states, actions = demo_windows(demo, starts, decoder.horizon)
    return refined_posterior_means(
        checkpoint.model, checkpoint.normalizer(states), actions, refine_steps, bound=checkpoint.latent_scale
    ).numpy()


def _restore(env: KitchenTaskEnv, demo: EpisodeRecord, step: int) -> np.ndarray:
    obs, _ = env.reset(seed=int(demo.seed), options={"qpos": demo.qpos[step], "qvel": demo.qvel[step]})
    return obs


def _run_skill(
    env: KitchenTaskEnv, decoder: SkillDecoder, obs: np.ndarray, z: np.ndarray, steps: int, watch: Sequence[str] = ()
) -> tuple[np.ndarray, set[str]]:
    """Execute skill z for ``steps`` env steps; also which subtasks of ``watch`` were done at some step."""
    decoder.start(z)
    done: set[str] = set()
    for k in range(steps):
        obs, _, _, _, _ = env.step(decoder.action(obs, k))
        if watch:
            done.update(subtasks_done(env.qpos, watch))
    return obs, done


def posterior_replay(
    env: KitchenTaskEnv, decoder: SkillDecoder, demo: EpisodeRecord, subtask: str, refine_steps: int = 0
) -> bool:
    """Replay the demonstration's own posterior skills from its start state; True if ``subtask`` got done.
    ``refine_steps``: see :func:`posterior_means`."""
    starts = replay_windows(demo, decoder.horizon)
    return replay_skills(env, decoder, demo, subtask, posterior_means(decoder, demo, starts, refine_steps))


def replay_skills(env: KitchenTaskEnv, decoder: SkillDecoder, demo: EpisodeRecord, subtask: str, zs: np.ndarray) -> bool:
    """Execute skills ``zs``, one per window of :func:`replay_windows`, in turn from the demonstration's
    start state; True if ``subtask`` got done."""
    starts = replay_windows(demo, decoder.horizon)
    if len(zs) != len(starts):
        raise ValueError(f"Got {len(zs)} skills for the {len(starts)} windows of replay_windows(demo, {decoder.horizon}).")
    return subtask in _replay_from(env, decoder, demo, starts, zs, (subtask,), stop_when_done=True)


def _replay_from(
    env: KitchenTaskEnv,
    decoder: SkillDecoder,
    demo: EpisodeRecord,
    starts: Sequence[int],
    zs: np.ndarray,
    watch: Sequence[str],
    stop_when_done: bool = False,
) -> set[str]:
    """Execute ``zs`` (one per window at ``starts``, consecutive windows of :func:`replay_windows`) from
    the recorded state at ``starts[0]``; the subtasks of ``watch`` done at some step."""
    obs = _restore(env, demo, starts[0])
    # An end-aligned last window overlaps its predecessor: run only the steps the demonstration has left.
    steps = [b - a for a, b in zip(starts, starts[1:])] + [decoder.horizon]
    done: set[str] = set()
    for z, n in zip(zs, steps):
        obs, now = _run_skill(env, decoder, obs, z, n, watch=watch)
        done |= now
        if stop_when_done and done >= set(watch):
            break
    return done


def end_effector(env: KitchenTaskEnv, qpos: np.ndarray) -> np.ndarray:
    """World position of the end-effector site for a simulator configuration (env state is kept)."""
    kitchen = env.unwrapped
    model, data = kitchen.model, kitchen.data
    saved = data.qpos.copy()
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    position = data.site_xpos[model.site("end_effector").id].copy()
    data.qpos[:] = saved
    mujoco.mj_kinematics(model, data)
    return position


def full_windows(demo: EpisodeRecord, horizon: int) -> range:
    """Start steps of the demonstration's full, non-overlapping windows."""
    return range(0, len(demo.actions) - horizon + 1, horizon)


def _end_effector_error(env: KitchenTaskEnv, demo: EpisodeRecord, step: int) -> float:
    """Distance (metres) of the env's end effector now from the demonstration's at ``step``."""
    reached = env.unwrapped.data.site_xpos[env.unwrapped.model.site("end_effector").id].copy()
    return float(np.linalg.norm(reached - end_effector(env, demo.qpos[step])))


def one_skill_errors(
    env: KitchenTaskEnv, decoder: SkillDecoder, demo: EpisodeRecord, refine_steps: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """For each full window: end-effector and gripper-opening errors (metres) after executing its z once.
    ``refine_steps``: see :func:`posterior_means`."""
    horizon = decoder.horizon
    starts = list(full_windows(demo, horizon))
    zs = posterior_means(decoder, demo, starts, refine_steps)
    errors = [window_errors(env, decoder, demo, start, z) for start, z in zip(starts, zs)]
    return np.asarray([e for e, _ in errors]), np.asarray([g for _, g in errors])


def window_errors(
    env: KitchenTaskEnv, decoder: SkillDecoder, demo: EpisodeRecord, start: int, z: np.ndarray
) -> tuple[float, float]:
    """End-effector and gripper-opening errors (metres) of skill z executed from the demonstration's
    recorded state at ``start``, against the demonstration H steps later."""
    horizon = decoder.horizon
    obs = _restore(env, demo, start)
    _run_skill(env, decoder, obs, z, horizon)
    opening = env.qpos[list(FINGER_QPOS)].sum()
    grip = float(abs(opening - demo.qpos[start + horizon][list(FINGER_QPOS)].sum()))
    return _end_effector_error(env, demo, start + horizon), grip


@dataclass
class SubtaskFidelity:
    """Fidelity of a checkpoint's skills on fresh demonstrations of one subtask.

    :param subtask: the subtask
    :param demonstrations: how many demonstrations were replayed
    :param replay_completed: how many posterior replays completed the subtask
    :param ee_error: one-skill end-effector errors (metres), one per window
    :param grip_error: one-skill gripper-opening errors (metres), one per window
    :param window_demo: index of each window's demonstration (for :func:`median_interval`)
    """

    subtask: str
    demonstrations: int
    replay_completed: int
    ee_error: np.ndarray = field(repr=False)
    grip_error: np.ndarray = field(repr=False)
    window_demo: np.ndarray = field(repr=False)

    def summary(self) -> dict:
        """Median and 90th percentiles in centimetres (with the median's 90% bootstrap interval over
        demonstrations), replay share."""
        cm = lambda values, q: float(np.quantile(values, q) * 100)  # noqa: E731
        by_demo = [self.ee_error[self.window_demo == i] for i in range(self.demonstrations)]
        return {
            "subtask": self.subtask,
            "demonstrations": self.demonstrations,
            "replay_completed": self.replay_completed,
            "replay_share": self.replay_completed / self.demonstrations,
            "windows": int(len(self.ee_error)),
            "ee_error_cm_median": cm(self.ee_error, 0.5),
            "ee_error_cm_median_interval": [100 * x for x in median_interval(by_demo)],
            "ee_error_cm_p90": cm(self.ee_error, 0.9),
            "grip_error_cm_median": cm(self.grip_error, 0.5),
            "grip_error_cm_p90": cm(self.grip_error, 0.9),
        }


def subtask_fidelity(
    decoder: SkillDecoder,
    subtask: str,
    demos: Sequence[EpisodeRecord],
    env: KitchenTaskEnv | None = None,
    refine_steps: int = 0,
) -> SubtaskFidelity:
    """Posterior replay and one-skill fidelity of ``decoder`` on demonstrations of ``subtask``
    (``refine_steps``: see :func:`posterior_means`)."""
    env = env or KitchenTaskEnv(SUBTASKS)
    completed, ee, grip, index = 0, [], [], []
    for i, demo in enumerate(demos):
        completed += posterior_replay(env, decoder, demo, subtask, refine_steps)
        e, g = one_skill_errors(env, decoder, demo, refine_steps)
        ee.append(e)
        grip.append(g)
        index.append(np.full(len(e), i))
    return SubtaskFidelity(subtask, len(demos), completed, np.concatenate(ee), np.concatenate(grip), np.concatenate(index))


def prior_task_rollouts(decoder: SkillDecoder, task: str, episodes: int, seed: int = 0, max_steps: int | None = None) -> dict:
    """Episodes of prior-sampled skills on a kitchen task (no RL), counted in the task's order and in any order.

    :param decoder: the skills
    :param task: a task code of :data:`~sb3_skip.envs.kitchen.TASKS` (``"k"``, ``"mkb"``, ...)
    :param episodes: number of episodes (seeds ``seed .. seed + episodes - 1``)
    :param max_steps: episode length; default the task's horizon
    :return: mean ordered subtasks per episode (what the task reward counts), and for each of the
        task's subtasks the number of episodes in which it got done (any order)
    """
    if task not in TASKS:
        raise ValueError(f"Unknown task {task!r}; tasks are {sorted(TASKS)}.")
    subtasks = validate_subtasks(TASKS[task].subtasks)
    horizon = max_steps or TASKS[task].horizon
    env = KitchenTaskEnv(subtasks)
    results = [rollout_prior_skills(env, decoder, seed + episode, max_steps=horizon) for episode in range(episodes)]
    ordered = [r.ordered_completed for r in results]
    any_order = {s: sum(s in r.subtasks_completed for r in results) for s in subtasks}
    return {
        "task": task,
        "episodes": episodes,
        "episode_steps": horizon,
        "ordered_subtasks_per_episode": float(np.mean(ordered)),
        "success": float(np.mean([n == len(subtasks) for n in ordered])),
        "episodes_completing_each_subtask": any_order,
    }


# ---------------------------------------------------------------------------- chained subtasks

#: Base of the two-subtask demonstrations' seeds (:func:`chained_demonstrations`): one block of
#: 10,000 per ordered pair, above the one-subtask blocks of :data:`FIDELITY_SEED_BASE`.
CHAIN_SEED_BASE = 3_000_000


def chain_seeds(pair: Sequence[str], count: int) -> list[int]:
    """The first ``count`` demonstration seeds of an ordered pair of subtasks."""
    block = len(SUBTASKS) * SUBTASKS.index(pair[0]) + SUBTASKS.index(pair[1])
    return [CHAIN_SEED_BASE + 10_000 * block + i for i in range(count)]


def chained_demonstrations(
    env: KitchenTaskEnv, pair: Sequence[str], count: int, action_noise: float = DEMO_ACTION_NOISE, pace: str = "steady"
) -> list[EpisodeRecord]:
    """``count`` scripted demonstrations of two subtasks in order (``pair``) that complete both.

    :param env: a kitchen env (any task; the demonstration sets its own subtasks)
    :param pair: the ordered subtasks, e.g. ``("kettle", "bottom burner")``; the seeds are the pair's
        own (:func:`chain_seeds`), so every checkpoint is measured on the same demonstrations
    :param count: how many completed demonstrations to return
    :param action_noise: the dataset's action noise
    :param pace: the expert's pace (see :func:`fresh_demonstrations`)
    """
    from sb3_skip.experts import rollout_expert

    pair = validate_subtasks(pair)
    if len(pair) != 2 or pair[0] == pair[1]:
        raise ValueError(f"A pair is two different subtasks, got {list(pair)}.")
    demos: list[EpisodeRecord] = []
    for seed in chain_seeds(pair, 4 * count):
        demo = rollout_expert(env, list(pair), seed, action_noise=action_noise, pace=pace)
        if list(demo.subtasks_completed[:2]) == list(pair):
            demos.append(demo)
        if len(demos) == count:
            return demos
    raise RuntimeError(f"The scripted expert completed {list(pair)} in only {len(demos)} of {4 * count} tries.")


def first_done_step(demo: EpisodeRecord, subtask: str) -> int:
    """The first recorded step at which ``subtask`` is done."""
    for step, qpos in enumerate(demo.qpos):
        if subtask in subtasks_done(qpos, (subtask,)):
            return step
    raise ValueError(f"The demonstration (seed {demo.seed}) never completes {subtask!r}.")


@dataclass
class ChainReplay:
    """Posterior replay of one two-subtask demonstration (:func:`chain_replay`).

    :param both: the replay from the start state completed both subtasks
    :param second: the replay of the second part, from the recorded state at the first window
        boundary after the first subtask is done, completed the second subtask
    :param ee_error: one-skill end-effector errors (metres) of the second part's full windows
    """

    both: bool
    second: bool
    ee_error: np.ndarray = field(repr=False)


def chain_replay(env: KitchenTaskEnv, decoder: SkillDecoder, demo: EpisodeRecord, pair: Sequence[str]) -> ChainReplay:
    """Can the skills do the second subtask of ``pair`` from where the first ends? (module docstring)

    The second part begins at the first window of :func:`replay_windows` that starts once the first
    subtask is done, so errors of the first part do not carry into it.
    """
    first, second = pair
    starts = replay_windows(demo, decoder.horizon)
    zs = posterior_means(decoder, demo, starts)
    both = set(pair) <= _replay_from(env, decoder, demo, starts, zs, pair, stop_when_done=True)
    done_at = first_done_step(demo, first)
    boundary = next((i for i, s in enumerate(starts) if s >= done_at), None)
    if boundary is None:
        raise ValueError(f"The demonstration (seed {demo.seed}) has no window after {first!r} is done.")
    tail = _replay_from(env, decoder, demo, starts[boundary:], zs[boundary:], (second,), stop_when_done=True)
    full = [(s, z) for s, z in zip(starts[boundary:], zs[boundary:]) if s + decoder.horizon < len(demo.actions)]
    errors = np.asarray([window_errors(env, decoder, demo, s, z)[0] for s, z in full])
    return ChainReplay(both, second in tail, errors)


def second_part_replays(
    env: KitchenTaskEnv, decoder: SkillDecoder, demo: EpisodeRecord, pair: Sequence[str]
) -> list[tuple[int, bool]]:
    """The second subtask of ``pair`` replayed from each window boundary between the two completions.

    For every window of :func:`replay_windows` that starts once the first subtask is done and
    before the second is, the demonstration's posterior means are executed from its recorded state
    there. Returned per start, in order: how many skills the demonstration still took to get the
    second subtask done (1: it got done within that window), and whether the replay did it.
    """
    first, second = pair
    starts = replay_windows(demo, decoder.horizon)
    zs = posterior_means(decoder, demo, starts)
    begin, end = first_done_step(demo, first), first_done_step(demo, second)
    if end <= begin:
        raise ValueError(f"The demonstration (seed {demo.seed}) does {second!r} before {first!r}.")
    results = []
    for i, start in enumerate(starts):
        if begin <= start < end:
            ahead = sum(1 for s in starts[i:] if s < end)
            done = second in _replay_from(env, decoder, demo, starts[i:], zs[i:], (second,), stop_when_done=True)
            results.append((ahead, done))
    return results
