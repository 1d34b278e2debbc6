"""Collect SkiP's noisy offline dataset: scripted expert demonstrations plus random-action trajectories.

As in the paper's released code, the noisy half is one random trajectory per expert one: each starts
from a state drawn uniformly from the expert data (joint positions copied into the simulator,
velocities zero) and runs 200 steps of uniform random actions. Episodes are generated in parallel
worker processes; every episode's seed derives from ``(seed, kind, index)``, so the dataset does not
depend on the number of workers.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from sb3_skip.envs.episode import EpisodeRecord
from sb3_skip.envs.kitchen import SUBTASKS, KitchenTaskEnv
from sb3_skip.envs.recording import EpisodeRecorder

#: Standard deviation of the action noise in expert demonstrations ("small action noise").
DEMO_ACTION_NOISE = 0.05
#: Length of each random-action trajectory (env steps).
RANDOM_EPISODE_STEPS = 200
#: Attempts per demonstration before giving up (only completed demonstrations are kept).
MAX_DEMO_ATTEMPTS = 8
#: A demonstration is cut after this many steps per subtask.
DEMO_STEPS_PER_SUBTASK = 350

_ENV: KitchenTaskEnv | None = None


def _episode_seed(seed: int, kind: int, index: int, attempt: int = 0) -> int:
    """A 32-bit seed for one episode, independent of which worker runs it."""
    return int(np.random.SeedSequence([seed, kind, index, attempt]).generate_state(1)[0])


def _worker_env() -> KitchenTaskEnv:
    # One env per worker process, built lazily after the fork (MuJoCo state is not shared).
    global _ENV
    if _ENV is None:
        _ENV = KitchenTaskEnv(subtasks=SUBTASKS)
    return _ENV


def expert_episode(
    seed: int,
    index: int,
    lengths: Sequence[int] = (3, 4),
    action_noise: float = DEMO_ACTION_NOISE,
    ordering: str = "uniform",
    pace: str = "steady",
) -> EpisodeRecord | None:
    """One completed scripted demonstration of a random ordered combination of subtasks.

    :param seed: the collection's seed
    :param index: which demonstration
    :param lengths: allowed numbers of subtasks per demonstration
    :param action_noise: standard deviation of the Gaussian noise added to the expert's actions
    :param ordering: how the subtasks after the first are ordered, a key of
        :data:`~sb3_skip.experts.expert.SUBTASK_ORDERINGS`
    :param pace: how the expert goes from one subtask to the next (:data:`~sb3_skip.experts.motion.PACES`)
    :return: the first attempt that completed all its subtasks, or ``None``
    """
    from sb3_skip.experts import SUBTASK_ORDERINGS, rollout_expert, sample_subtask_sequence

    env = _worker_env()
    successors = SUBTASK_ORDERINGS[ordering]
    for attempt in range(MAX_DEMO_ATTEMPTS):
        episode_seed = _episode_seed(seed, 0, index, attempt)
        rng = np.random.default_rng(episode_seed)
        subtasks = sample_subtask_sequence(rng, lengths=lengths, successor_weights=successors)
        record = rollout_expert(
            env,
            subtasks,
            episode_seed,
            action_noise=action_noise,
            max_steps=DEMO_STEPS_PER_SUBTASK * len(subtasks),
            pace=pace,
        )
        if all(name in record.subtasks_completed for name in subtasks):
            return record
    return None


def random_episode(seed: int, index: int, start_qpos: np.ndarray, steps: int | None = None) -> EpisodeRecord:
    """A trajectory of uniform random actions from a given simulator state (velocities zero).

    :param seed: the collection's seed
    :param index: which random trajectory
    :param start_qpos: joint positions (30,) to start from, taken from the expert data
    :param steps: number of random actions (default :data:`RANDOM_EPISODE_STEPS`)
    """
    steps = RANDOM_EPISODE_STEPS if steps is None else steps
    env = _worker_env()
    episode_seed = _episode_seed(seed, 1, index)
    rng = np.random.default_rng(episode_seed)
    obs, _ = env.reset(seed=episode_seed, options={"qpos": start_qpos})
    recorder = EpisodeRecorder(obs, env.unwrapped.data)
    for action in rng.uniform(-1.0, 1.0, size=(steps, 9)).astype(np.float32):
        obs, _, _, _, _ = env.step(action)
        recorder.add(action, obs)
    return recorder.record("random", episode_seed)


def _expert_job(args: tuple[int, int, float, str, str]) -> tuple[int, EpisodeRecord | None]:
    seed, index, action_noise, ordering, pace = args
    return index, expert_episode(seed, index, action_noise=action_noise, ordering=ordering, pace=pace)


def _random_job(args: tuple[int, int, np.ndarray]) -> tuple[int, EpisodeRecord]:
    seed, index, start_qpos = args
    return index, random_episode(seed, index, start_qpos)


def _run_jobs(function, jobs: list, workers: int, desc: str, progress: bool) -> dict:
    results: dict = {}
    bar = tqdm(total=len(jobs), desc=desc, disable=not progress, unit="ep")
    if workers <= 1:
        for job in jobs:
            index, value = function(job)
            results[index] = value
            bar.update()
    else:
        with mp.get_context("fork").Pool(workers) as pool:
            for index, value in pool.imap_unordered(function, jobs, chunksize=1):
                results[index] = value
                bar.update()
    bar.close()
    return results


def collect_episodes(
    n_expert: int = 601,
    n_random: int = 601,
    workers: int = 2,
    seed: int = 0,
    progress: bool = True,
    demo_noise: float = DEMO_ACTION_NOISE,
    ordering: str = "uniform",
    pace: str = "steady",
) -> list[EpisodeRecord]:
    """Generate the expert demonstrations, then the random trajectories started from their states.

    :param n_expert: number of completed expert demonstrations
    :param n_random: number of random-action trajectories
    :param workers: parallel worker processes
    :param seed: seed of the whole collection
    :param progress: show progress bars
    :param demo_noise: standard deviation of the action noise in the expert demonstrations
    :param ordering: how each demonstration orders its subtasks after the first: ``uniform``, or
        ``chained`` (:data:`~sb3_skip.experts.expert.CHAINED_SUCCESSOR_WEIGHTS`)
    :param pace: how the expert goes from one subtask to the next: a key of
        :data:`~sb3_skip.experts.motion.PACES`
    :return: expert episodes first, then random ones, each in index order
    """
    from sb3_skip.experts import SUBTASK_ORDERINGS
    from sb3_skip.experts.motion import PACES

    if ordering not in SUBTASK_ORDERINGS:
        raise ValueError(f"Unknown subtask ordering {ordering!r}; choose one of {sorted(SUBTASK_ORDERINGS)}.")
    if pace not in PACES:
        raise ValueError(f"Unknown expert pace {pace!r}; choose one of {list(PACES)}.")
    if not (math.isfinite(demo_noise) and 0 <= demo_noise <= 1):
        raise ValueError(f"The demonstrations' action noise must be a standard deviation in [0, 1], got {demo_noise}.")
    if n_expert < 1 and n_random > 0:
        raise ValueError("Random trajectories start from expert states: collect at least one expert demonstration.")
    if n_expert < 0 or n_random < 0 or workers < 1:
        raise ValueError(f"Counts must be >= 0 and workers >= 1, got expert={n_expert}, random={n_random}, workers={workers}.")
    experts = _run_jobs(
        _expert_job, [(seed, i, demo_noise, ordering, pace) for i in range(n_expert)], workers, "expert demos", progress
    )
    failed = [i for i, record in experts.items() if record is None]
    if failed:
        raise RuntimeError(
            f"{len(failed)} expert demonstrations failed {MAX_DEMO_ATTEMPTS} attempts each (indices {failed[:10]})."
        )
    expert_records = [experts[i] for i in range(n_expert)]
    rng = np.random.default_rng(_episode_seed(seed, 2, 0))
    jobs = []
    for index in range(n_random):
        source = expert_records[int(rng.integers(n_expert))]
        jobs.append((seed, index, source.qpos[int(rng.integers(len(source.qpos)))].copy()))
    randoms = _run_jobs(_random_job, jobs, workers, "random trajectories", progress)
    return expert_records + [randoms[i] for i in range(n_random)]


def collect_dataset(
    n_expert: int = 601,
    n_random: int = 601,
    out: str | os.PathLike = "data/kitchen-noisy-v0",
    workers: int = 2,
    seed: int = 0,
    overwrite: bool = False,
    progress: bool = True,
    demo_noise: float = DEMO_ACTION_NOISE,
    ordering: str = "uniform",
    pace: str = "steady",
) -> Path:
    """Collect the noisy offline dataset and write it as a local Minari dataset.

    :param n_expert: number of completed expert demonstrations
    :param n_random: number of random-action trajectories
    :param out: dataset folder (its name, like ``kitchen-noisy-v0``, is the Minari id)
    :param workers: parallel worker processes
    :param seed: seed of the whole collection
    :param overwrite: replace an existing dataset at ``out``
    :param progress: show progress bars
    :param demo_noise: standard deviation of the action noise in the expert demonstrations (recorded in
        the metadata as ``demo_action_noise``; the fidelity benchmark's demonstrations use it)
    :param ordering: how each demonstration orders its subtasks after the first (``uniform`` or
        ``chained``; recorded in the metadata as ``subtask_ordering``)
    :param pace: how the expert goes from one subtask to the next (a key of
        :data:`~sb3_skip.experts.motion.PACES`; recorded in the metadata as ``expert_pace``)
    :return: the dataset folder
    """
    from sb3_skip.data.dataset import dataset_id_from_path, write_dataset
    from sb3_skip.experts import SUBTASK_ORDERINGS, ControllerGains

    # Fail before minutes of collection, not after.
    dataset_id_from_path(out)
    if Path(out).exists() and not overwrite:
        raise FileExistsError(f"{out} already exists; pass --overwrite to replace it.")
    # collect_episodes checks the noise and the ordering before it starts.
    records = collect_episodes(
        n_expert,
        n_random,
        workers=workers,
        seed=seed,
        progress=progress,
        demo_noise=demo_noise,
        ordering=ordering,
        pace=pace,
    )
    metadata = {
        "n_expert": n_expert,
        "n_random": n_random,
        "seed": seed,
        "demo_action_noise": demo_noise,
        "subtask_ordering": ordering,
        "expert_pace": pace,
        "successor_weights": SUBTASK_ORDERINGS[ordering] or {},
        "random_episode_steps": RANDOM_EPISODE_STEPS,
        # The expert's smoothing decides how imitable the demonstrations are (None: unsmoothed).
        "expert_max_accel": ControllerGains.max_accel,
        "expert_max_turn": ControllerGains.max_turn,
        "expert_max_action": ControllerGains.max_action,
    }
    return write_dataset(records, out, overwrite=overwrite, extra_metadata=metadata)
