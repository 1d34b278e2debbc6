"""Env steps/s of the raw FrankaKitchen-v1, of SkiP's task env, and of the scripted expert in the loop.

Usage: python benchmarks/bench_env_speed.py [--steps 2000] [--rounds 5]

All three run in this one process, interleaved round by round, so machine load affects them alike;
the table reports the median over rounds and the ratio to the raw env.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import gymnasium_robotics  # noqa: E402
import numpy as np  # noqa: E402

import sb3_skip  # noqa: E402,F401  (registers the task ids)
from sb3_skip.envs import SUBTASKS, KitchenTaskEnv  # noqa: E402
from sb3_skip.experts import ScriptedExpert, sample_subtask_sequence  # noqa: E402

gym.register_envs(gymnasium_robotics)


def time_random(env: gym.Env, steps: int, rng: np.random.Generator) -> float:
    """Steps/s of an env driven by uniform random actions (resets included)."""
    env.reset(seed=int(rng.integers(1 << 31)))
    actions = rng.uniform(-1, 1, size=(steps, 9))
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def time_expert(env: KitchenTaskEnv, steps: int, rng: np.random.Generator) -> float:
    """Steps/s of the task env with the scripted expert computing every action."""
    done = 0
    start = time.perf_counter()
    while done < steps:
        env.reset(seed=int(rng.integers(1 << 31)))
        expert = ScriptedExpert(env, sample_subtask_sequence(rng), rng, action_noise=0.05)
        while done < steps:
            action = expert.act()
            if action is None:
                break
            env.step(action)
            done += 1
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000, help="steps per env per round")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    raw = gym.make("FrankaKitchen-v1")
    task = gym.make("KitchenMicrowaveKettleBottomBurner-v0")
    expert_env = KitchenTaskEnv(SUBTASKS)
    rates: dict[str, list[float]] = {"raw FrankaKitchen-v1": [], "task env (gym.make)": [], "task env + scripted expert": []}
    for _ in range(args.rounds):
        rates["raw FrankaKitchen-v1"].append(time_random(raw, args.steps, rng))
        rates["task env (gym.make)"].append(time_random(task, args.steps, rng))
        rates["task env + scripted expert"].append(time_expert(expert_env, args.steps, rng))
    base = float(np.median(rates["raw FrankaKitchen-v1"]))
    print(f"{args.rounds} rounds x {args.steps} steps, one process, median steps/s")
    print(f"{'env':<28} {'steps/s':>9} {'vs raw':>8} {'overhead':>9}")
    for name, values in rates.items():
        median = float(np.median(values))
        print(f"{name:<28} {median:>9.0f} {median / base:>8.3f} {base / median - 1:>+9.1%}")


if __name__ == "__main__":
    main()
