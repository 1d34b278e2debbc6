"""What does a trained PriorSAC agent do once its task's first subtask is done?

Usage: python experiments/after_first_subtask.py --model RUN/sac/ENV_1/ENV.zip --env ENV [--episodes 20] [--deterministic]
       [--then deterministic stochastic prior]

Runs the model in its skill env (as ``sb3-skip evaluate`` does) and, per skill step, records whether
the task's first subtask is done yet, which other subtasks got done (any order, not only the task's
next one) and the policy's divergence KL(pi(.|s) || p(.|s)) from the prior it was trained against.
Printed: the divergence before and after the first subtask, what the agent did after it, and the
order in which the kitchen's subtasks first got done in each episode (any subtask, before or after
the first). On a second subtask that the agent never learned (mk's kettle) this tells an agent that
stays near its prior after the first subtask (and so explores as the prior does) from one that left
it; the order shows an agent that does a later subtask of its task first (the prefix rule counts it
only once the earlier ones are done).
"""

from __future__ import annotations

import argparse
import os
from collections import Counter

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

from sb3_skip.envs.kitchen import SUBTASKS, subtasks_done  # noqa: E402
from sb3_skip.zoo.evaluation import load_agent, make_eval_env, skills_from_run  # noqa: E402


def act(model, obs, mode: str) -> np.ndarray:
    """One skill: the policy's mean (``deterministic``), a draw from it (``stochastic``) or from its prior (``prior``)."""
    if mode == "prior":
        with th.no_grad():
            scaled = model.policy.sample_prior(model.policy.obs_to_tensor(obs)[0])
        return model.policy.unscale_action(scaled.cpu().numpy())[0]
    return model.predict(obs, deterministic=mode == "deterministic")[0]


def run_episode(
    model, env, seed: int, deterministic: bool, then: str | None = None
) -> tuple[list[float], list[float], set[str], int | None, tuple[str, ...], int]:
    """Divergences before / after the first subtask, the other subtasks done after it, its skill step,
    the kitchen's subtasks in the order they first got done (checked at skill boundaries), and the
    task's subtasks completed at the end. ``then`` (``deterministic``, ``stochastic``, ``prior``)
    changes who acts once the first subtask is done; None keeps the policy as it acted before."""
    before_mode = "deterministic" if deterministic else "stochastic"
    obs, _ = env.reset(seed=seed)
    data = env.unwrapped.data
    before, after, later, first_at, order = [], [], set(), None, []
    done, step = False, 0
    while not done:
        with th.no_grad():
            kl = model.policy.divergence(model.policy.obs_to_tensor(obs)[0], model.kl_cap, model.prior_std_floor)
        (after if first_at is not None else before).append(float(kl[0]))
        action = act(model, obs, then if (then and first_at is not None) else before_mode)
        obs, _, terminated, truncated, info = env.step(action)
        step += 1
        order += [name for name in subtasks_done(data.qpos) if name not in order]
        if first_at is None and info.get("subtasks_completed", 0) >= 1:
            first_at, at_first = step, set(subtasks_done(data.qpos))
        elif first_at is not None:
            later |= set(subtasks_done(data.qpos)) - at_first
        done = terminated or truncated
    return before, after, later, first_at, tuple(order), int(info.get("subtasks_completed", 0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", required=True, help="a PriorSAC run's final model (.zip)")
    parser.add_argument("--env", required=True, help="the task's env id, e.g. KitchenMicrowaveKettle-v0")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--deterministic", action="store_true")
    parser.add_argument(
        "--then",
        nargs="+",
        choices=("deterministic", "stochastic", "prior"),
        default=None,
        help="who acts once the first subtask is done, each mode on the same episodes (the same seeds): the "
        "policy's mean, a draw from the policy, or the prior it was trained against (with its std scale); "
        "prints the task's subtasks completed per mode",
    )
    args = parser.parse_args()
    th.set_num_threads(1)
    model = load_agent(args.model, "sac")
    if not hasattr(model.policy, "divergence"):
        parser.error(f"{args.model} is not a PriorSAC model (its policy has no prior to diverge from).")
    skill_space, skills = skills_from_run(args.model)
    env, _ = make_eval_env(args.env, skill_space, skills)
    if args.then:
        handover(model, env, args)
        return
    before, after, firsts, later, orders = [], [], [], Counter(), Counter()
    for episode in range(args.episodes):
        b, a, other, first_at, order, _ = run_episode(model, env, args.seed + episode, args.deterministic)
        orders[order] += 1
        before += b
        after += a
        if first_at is not None:
            firsts.append(first_at)
            later.update(other)
    mode = "deterministic" if args.deterministic else "stochastic"
    print(f"{args.episodes} {mode} episodes of {args.env}; the first subtask done in {len(firsts)}", end="")
    print(f" (at skill step {np.median(firsts):.0f}, median)" if firsts else "")
    for name, values in (("before the first subtask", before), ("after it", after)):
        if values:
            q = np.quantile(values, [0.1, 0.5, 0.9])
            print(
                f"KL(pi || prior) {name}: mean {np.mean(values):.2f}, 10th / 50th / 90th {q[0]:.2f} / {q[1]:.2f} / {q[2]:.2f} nats"
            )
    print("other subtasks done after the first (episodes, any order):")
    for name in SUBTASKS:
        if later[name]:
            print(f"  {name:<14} {later[name]:>3}")
    print("subtasks in the order they first got done (episodes):")
    for order, count in orders.most_common():
        print(f"  {count:>3}  {' -> '.join(order) if order else '(none)'}")


def handover(model, env, args: argparse.Namespace) -> None:
    """The same episodes with each ``--then`` mode acting after the first subtask: the task's subtasks completed."""
    before = "deterministic" if args.deterministic else "stochastic"
    print(f"{args.episodes} episodes of {args.env}, the {before} policy until the first subtask is done, then:")
    for mode in args.then:
        runs = [run_episode(model, env, args.seed + e, args.deterministic, mode) for e in range(args.episodes)]
        completed = [run[5] for run in runs]
        counts, later = Counter(completed), Counter(name for run in runs for name in run[2])
        shown = ", ".join(f"{n} subtasks in {counts[n]}" for n in sorted(counts))
        others = ", ".join(f"{name} {later[name]}" for name in SUBTASKS if later[name]) or "none"
        print(f"  {mode:<13} mean {np.mean(completed):.2f}: {shown}; other subtasks done after the first: {others}")


if __name__ == "__main__":
    main()
