"""What did a preference run's reward model learn, and does it rank agents as the task does?

Usage:
  python experiments/reward_model_check.py --preference-dir PREF_DIR --env KitchenMicrowave-v0 \
      [--models NAME=MODEL.zip ...] [--skills SKILLS.pt] [--labels N] [--episodes 20] [--seed 1000]

PREF_DIR is the run's preference folder (``reward_model.pt``, ``state.pt``). Three checks:

1. **The labels**: of the first ``--labels`` labelled pairs (default all), how many compare two idle
   segments (no joint of the task's first subtask moves by 0.01 or more in either) and how those
   were answered: decisive (0 / 1) or equal (0.5).
2. **The reward at the start state**: r(s_0, z) of the final reward model over 2,000 skills drawn
   uniformly from the skill env's action space, at the task's start state (seed ``--seed``): how
   much the reward of doing nothing in particular depends on the skill code alone.
3. **Agents** (``--models``): each runs ``--episodes`` deterministic episodes; every skill step's
   (observation, skill) is scored by the reward model (its ensemble mean plus its ``reward_offset``,
   the reward the agent was trained on) and summed per episode. A reward model that gives an agent
   that fails the task a higher learned return than one that solves it is being exploited:
   optimising it undoes the task. With ``--critic NAME`` (one of the agents), that agent's critic
   also values every agent's first skill at the start state (the smaller of its twin Q's, mean over
   the episodes): a critic that ranks the agents otherwise than the learned return has learned its
   values from something other than the reward model's reward (for instance, from episodes that
   terminated: the kitchen ends an episode when its task is done).
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

from sb3_skip.envs.kitchen import TASKS  # noqa: E402
from sb3_skip.preferences.reward_model import RewardEnsemble  # noqa: E402
from sb3_skip.preferences.teachers import subtask_obs_indices  # noqa: E402
from sb3_skip.zoo.evaluation import load_agent, make_eval_env  # noqa: E402

#: A segment is idle when no joint of the subtask moves by this much in it (the teacher's tolerance).
IDLE_MOTION = 0.01


def label_composition(state_path: str, subtask: str, first: int | None) -> dict[str, int]:
    """Idle-vs-idle pairs among the first labels, and how they were answered."""
    labels = th.load(state_path, weights_only=False)["labels"]
    joints = subtask_obs_indices(subtask)

    def moved(obs: np.ndarray) -> np.ndarray:
        return np.abs(obs[:, :, joints] - obs[:, :1, joints]).max(axis=(1, 2))

    answers = np.asarray(labels["labels"])[:first]
    idle = ((moved(labels["obs0"]) < IDLE_MOTION) & (moved(labels["obs1"]) < IDLE_MOTION))[: len(answers)]
    return {
        "labels": len(answers),
        "idle_pairs": int(idle.sum()),
        "idle_decisive": int(np.isin(answers[idle], (0.0, 1.0)).sum()),
        "idle_equal": int((answers[idle] == 0.5).sum()),
    }


def start_state_rewards(reward_model: RewardEnsemble, env, seed: int, n: int = 2_000) -> np.ndarray:
    """r(s_0, z) for ``n`` skills drawn uniformly from the action space at the start state of ``seed``."""
    obs, _ = env.reset(seed=seed)
    low, high = env.action_space.low, env.action_space.high
    skills = np.random.default_rng(0).uniform(low, high, (n, len(low))).astype(np.float32)
    return reward_model.predict(np.repeat(np.asarray(obs, np.float32)[None], n, 0), skills)


def rollouts(model, env, reward_model: RewardEnsemble, episodes: int, seed: int) -> dict[str, np.ndarray]:
    """Learned return, true success and subtasks of ``episodes`` deterministic episodes, and each
    episode's first observation and skill."""
    learned, success, subtasks, first_obs, first_skill = [], [], [], [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        observations, skills, done, info = [], [], False, {}
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            observations.append(obs)
            skills.append(action)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        first_obs.append(observations[0])
        first_skill.append(skills[0])
        # The RL reward (mean + offset): episodes that end at success are shorter, so the offset counts.
        learned.append(float(reward_model.transition_rewards(np.asarray(observations), np.asarray(skills)).sum()))
        success.append(bool(info.get("is_success", False)))
        subtasks.append(int(info.get("subtasks_completed", 0)))
    return {
        "learned": np.asarray(learned),
        "success": np.asarray(success),
        "subtasks": np.asarray(subtasks),
        "first_obs": np.asarray(first_obs),
        "first_skill": np.asarray(first_skill),
    }


def critic_values(model, obs: np.ndarray, skills: np.ndarray) -> np.ndarray:
    """The smaller of a SAC model's twin Q's for a batch of observations and skills (env units)."""
    obs_tensor = model.policy.obs_to_tensor(obs)[0]
    actions = th.as_tensor(model.policy.scale_action(skills), dtype=th.float32, device=model.device)
    with th.no_grad():
        return th.min(th.cat(model.critic(obs_tensor, actions), dim=1), dim=1).values.cpu().numpy()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preference-dir", required=True, help="the run's preference folder")
    parser.add_argument("--env", required=True)
    parser.add_argument("--models", nargs="*", default=[], help="NAME=MODEL.zip pairs")
    parser.add_argument("--skills", default=None, help="the skills the agents acted with (default: the embedded ones)")
    parser.add_argument("--labels", type=int, default=None, help="look at the first N labels (default: all)")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--critic", default=None, help="NAME of one of --models whose critic values each agent's first skill")
    args = parser.parse_args()
    malformed = [pair for pair in args.models if "=" not in pair]
    if malformed:
        parser.error(f"--models takes NAME=MODEL.zip pairs, got {malformed}.")
    agents = dict(pair.split("=", 1) for pair in args.models)
    if args.critic is not None and args.critic not in agents:
        parser.error(f"--critic {args.critic!r} names none of --models ({', '.join(agents) or 'none given'}).")
    th.set_num_threads(1)
    task = next((t for t in TASKS.values() if t.env_id == args.env), None)
    if task is None:
        parser.error(f"{args.env} is not a kitchen task env")
    folder = os.path.join(args.preference_dir, "")
    reward_model = RewardEnsemble.load(folder + "reward_model.pt")
    env, _ = make_eval_env(args.env, True, args.skills)
    c = label_composition(folder + "state.pt", task.subtasks[0], args.labels)
    print(
        f"1. labels: of the first {c['labels']}, {c['idle_pairs']} compare two idle segments ({task.subtasks[0]} "
        f"untouched): {c['idle_decisive']} answered decisively, {c['idle_equal']} equal"
    )
    r = start_state_rewards(reward_model, env, args.seed)
    print(
        f"2. reward model version {reward_model.version}, r(start state, z) over {len(r)} uniform skills: mean {r.mean():.2f}, "
        f"sd {r.std():.2f}, 5th-95th percentile {np.quantile(r, 0.05):.2f} .. {np.quantile(r, 0.95):.2f}"
    )
    models = {name: load_agent(path) for name, path in agents.items()}
    critic = models.get(args.critic)
    if models:
        print(f"3. agents, {args.episodes} deterministic episodes each")
        q_column = f"  {args.critic}'s critic: Q(s0, first skill)" if critic is not None else ""
        print(f"{'agent':<24}{'task success':>14}{'learned return, mean +- sd':>30}{q_column}")
    for name, model in models.items():
        r = rollouts(model, env, reward_model, args.episodes, args.seed)
        line = f"{name:<24}{r['success'].mean():>14.0%}{r['learned'].mean():>22.2f} +- {r['learned'].std():.2f}"
        if critic is not None:
            line += f"{critic_values(critic, r['first_obs'], r['first_skill']).mean():>{len(q_column)}.2f}"
        print(line)


if __name__ == "__main__":
    main()
