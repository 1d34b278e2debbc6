"""Skill-space speed: the skill env against the raw task env, SubprocVecEnv scaling, PriorSAC updates.

Usage: python benchmarks/bench_skill_env.py [--skill-steps 300] [--rounds 3] [--gradient-steps 300]

All measured in this one process (the vec-env workers excepted), interleaved round by round:
1. env steps/s of the task env with random actions vs the skill env (skill steps/s x H, decoder
   in the loop, embedded default skills);
2. skill steps/s of 2 skill envs in a SubprocVecEnv vs 1 skill env (DummyVecEnv), and the same for
   the raw task env as a reference (every 4 ms env step is one pipe round trip);
3. gradient steps/s of prior-regularised SAC vs SB3's SAC with the same networks.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch as th  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv  # noqa: E402

from sb3_skip.algos import PriorSAC  # noqa: E402
from sb3_skip.envs import make_kitchen_task  # noqa: E402
from sb3_skip.wrappers import SkillEnv  # noqa: E402

TASK = "mkb"


def skill_env():
    return SkillEnv(make_kitchen_task(TASK))


def raw_env():
    return make_kitchen_task(TASK)


def rate(env, steps: int, rng: np.random.Generator) -> float:
    """Steps/s of an env under random actions (resets included)."""
    env.reset(seed=int(rng.integers(1 << 30)))
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vec_rate(vec, steps: int) -> float:
    """Skill steps/s summed over a VecEnv's envs."""
    vec.reset()
    actions = np.stack([vec.action_space.sample() for _ in range(vec.num_envs)])
    start = time.perf_counter()
    for _ in range(steps // vec.num_envs):
        vec.step(actions)
    return (steps // vec.num_envs) * vec.num_envs / (time.perf_counter() - start)


def gradient_rate(model, steps: int) -> float:
    """Gradient steps/s of an off-policy model (its buffer already filled)."""
    start = time.perf_counter()
    model.train(gradient_steps=steps, batch_size=256)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--skill-steps", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--gradient-steps", type=int, default=300)
    args = parser.parse_args()
    th.set_num_threads(1)
    rng = np.random.default_rng(0)
    raw, skills = make_kitchen_task(TASK), skill_env()
    horizon = skills.horizon
    raw_rates, skill_rates = [], []
    for _ in range(args.rounds):
        raw_rates.append(rate(raw, args.skill_steps * horizon, rng))
        skill_rates.append(rate(skills, args.skill_steps, rng) * horizon)
    raw_rate, skill_rate = float(np.median(raw_rates)), float(np.median(skill_rates))
    print(
        f"1. env steps/s, median of {args.rounds} rounds: raw task env {raw_rate:.0f}, "
        f"skill env x H {skill_rate:.0f}, ratio {skill_rate / raw_rate:.3f}"
    )

    for name, make, steps in (("skill", skill_env, args.skill_steps), ("raw", raw_env, args.skill_steps * horizon)):
        single = DummyVecEnv([make])
        double = SubprocVecEnv([make, make], start_method="fork")
        one, two = [], []
        for _ in range(args.rounds):
            one.append(vec_rate(single, steps))
            two.append(vec_rate(double, 2 * steps))
        double.close()
        label = "skill steps/s" if name == "skill" else "   raw env steps/s (reference)"
        print(
            f"2. {label}: 1 env {np.median(one):.1f}, 2-env SubprocVecEnv {np.median(two):.1f}, "
            f"speed-up {np.median(two) / np.median(one):.2f}x"
        )

    env = skill_env()
    prior_sac = PriorSAC(
        "PriorSACPolicy",
        env,
        learning_starts=300,
        buffer_size=2000,
        seed=0,
        verbose=0,
        policy_kwargs=dict(net_arch=dict(pi=[], qf=[256] * 6), activation_fn=th.nn.LeakyReLU),
    )
    # SB3's SAC with the same critics and an actor of the prior's size (7 hidden layers of 128).
    sac = SAC(
        "MlpPolicy",
        env,
        learning_starts=300,
        buffer_size=2000,
        seed=0,
        verbose=0,
        policy_kwargs=dict(net_arch=dict(pi=[128] * 7, qf=[256] * 6), activation_fn=th.nn.LeakyReLU),
    )
    for model in (prior_sac, sac):
        model.learn(total_timesteps=model.learning_starts + 1)  # fills the buffer, sets up the logger
    prior_rates, sac_rates = [], []
    for _ in range(args.rounds):  # interleaved, so a slow patch of the machine hits both
        prior_rates.append(gradient_rate(prior_sac, args.gradient_steps // args.rounds))
        sac_rates.append(gradient_rate(sac, args.gradient_steps // args.rounds))
    prior_rate, sac_rate = float(np.median(prior_rates)), float(np.median(sac_rates))
    print(
        f"3. gradient steps/s (batch 256, 1 thread), median of {args.rounds} rounds: PriorSAC {prior_rate:.1f}, "
        f"SAC {sac_rate:.1f}, ratio {prior_rate / sac_rate:.3f}"
    )


if __name__ == "__main__":
    main()
