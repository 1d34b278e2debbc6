"""Evaluate a trained agent on a kitchen task: success table and an optional headless video."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from sb3_skip.envs.kitchen import TASKS
from sb3_skip.wrappers.skill_env import SkillEnv

#: Video frame size; frames are rendered without shadows or reflections (see FrameRecorder).
VIDEO_SIZE = 256


def load_agent(path: str | os.PathLike, algo: str | None = None):
    """Load a saved SB3 model with the algorithm class the zoo uses for ``algo``.

    :param path: the model zip
    :param algo: zoo algorithm name; ``None`` infers it (:func:`infer_algo`)
    """
    from rl_zoo3.utils import ALGOS

    from sb3_skip.zoo.train import register_zoo_algorithms

    register_zoo_algorithms()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"No saved agent at {path}.")
    algo = algo or infer_algo(path)
    if algo not in ALGOS:
        raise ValueError(f"Unknown --algo {algo}; known: {sorted(ALGOS)}.")
    try:
        return ALGOS[algo].load(path, device="cpu")
    except KeyError as error:  # e.g. a TQC zip loaded as SAC: parameters the class does not have
        inferred = infer_algo(path, default=None)
        hint = f" (the file looks like --algo {inferred})" if inferred and inferred != algo else ""
        raise ValueError(f"{path} was not saved by --algo {algo}{hint}: pass the algorithm it was trained with.") from error


#: The module of the policy class recorded in a model zip, and the zoo algorithm it belongs to.
_POLICY_MODULE_ALGOS = {
    "sb3_skip.algos.prior_sac.policies": "sac",
    "sb3_contrib.tqc.policies": "tqc",
    "stable_baselines3.td3.policies": "td3",
    "stable_baselines3.sac.policies": "atomic_sac",
    "stable_baselines3.common.policies": "ppo",
}


def infer_algo(path: str | os.PathLike, default: str | None = "sac") -> str | None:
    """The zoo algorithm of a saved model: the zoo run folder's name (``logs/ALGO/ENV_N/``), else the zip's policy class.

    :param path: the model zip
    :param default: returned when neither tells
    """
    import json
    import zipfile

    from rl_zoo3.utils import ALGOS

    path = Path(path)
    # RL Zoo saves a run as <log folder>/<algo>/<env id>_<n>/<env id>.zip (best_model.zip beside it).
    if path.parent.parent.name in ALGOS and (path.parent / path.parent.name.rsplit("_", 1)[0] / "config.yml").is_file():
        return path.parent.parent.name
    try:
        with zipfile.ZipFile(path) as archive:
            module = json.loads(archive.read("data")).get("policy_class", {}).get("__module__", "")
    except (KeyError, ValueError, zipfile.BadZipFile):
        return default
    return _POLICY_MODULE_ALGOS.get(module, default)


def _run_files(model_path: str | os.PathLike, name: str) -> list[Path]:
    """A zoo run's saved ``config.yml`` or ``args.yml`` beside a model zip (``<run>/<env id>/NAME``), first match first."""
    model_path = Path(model_path)
    return [path for path in (model_path.parent / model_path.stem / name, *model_path.parent.glob(f"*/{name}")) if path.is_file()]


def env_kwargs_from_run(model_path: str | os.PathLike) -> dict[str, Any]:
    """The ``--env-kwargs`` a zoo run trained with (its saved ``args.yml``; {} when there is none)."""
    for path in _run_files(model_path, "args.yml"):
        with open(path) as f:
            return dict(dict(yaml.load(f, Loader=yaml.UnsafeLoader)).get("env_kwargs") or {})
    return {}


def skills_from_run(model_path: str | os.PathLike) -> tuple[bool, str | None]:
    """Whether a zoo run acted in skill space, and with which skills, from its saved config.yml."""
    for config in _run_files(model_path, "config.yml"):
        with open(config) as f:
            items = dict(yaml.load(f, Loader=yaml.UnsafeLoader))
        for wrapper in items.get("env_wrapper") or []:
            for name, kwargs in wrapper.items():
                if name.endswith("SkillEnv"):
                    return True, (kwargs or {}).get("skills")
        return False, None
    return True, None


class FrameRecorder(gym.Wrapper):
    """Keeps a rendered frame after every (atomic) step; place it under the skill env.

    Rendering uses fast settings: no multisampling, shadows or reflections.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.frames: list[np.ndarray] = []
        self._fast = False

    def _render(self) -> None:
        if not self._fast:
            import mujoco

            # Before the offscreen context exists: no multisampling buffer.
            self.env.unwrapped.model.vis.quality.offsamples = 0
            renderer = self.env.unwrapped.robot_env.mujoco_renderer
            viewer = renderer._get_viewer("rgb_array")
            viewer.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            viewer.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            self._fast = True
        self.frames.append(self.env.render())

    def reset(self, **kwargs: Any):
        out = self.env.reset(**kwargs)
        self._render()
        return out

    def step(self, action):
        out = self.env.step(action)
        self._render()
        return out


@dataclass
class EvaluationResult:
    """Outcome of an evaluation.

    :param subtasks: ordered subtasks completed in each episode
    :param successes: whether each episode completed the whole task
    :param returns: episode returns
    """

    subtasks: list[int]
    successes: list[bool]
    returns: list[float]

    def write_json(self, path: str | os.PathLike, **info: Any) -> Path:
        """Write the result (atomically) as JSON: ``info``, the episodes and their means.

        :param path: the file
        :param info: further keys (the model, the env, the mode)
        """
        import json

        from sb3_skip.common.atomic import atomic_write_bytes

        data = {
            **info,
            "episodes": len(self.subtasks),
            "mean_subtasks": float(np.mean(self.subtasks)),
            "success_rate": float(np.mean(self.successes)),
            "mean_return": float(np.mean(self.returns)),
            "subtasks": self.subtasks,
            "successes": self.successes,
            "returns": self.returns,
        }
        return atomic_write_bytes(json.dumps(data, indent=1).encode(), path)

    def table(self, task: str) -> str:
        """The result as a markdown table row with its header (task = the task's short name)."""
        return "\n".join(
            [
                "| task | episodes | mean subtasks completed | task success | mean return |",
                "|---|---|---|---|---|",
                f"| {task} | {len(self.subtasks)} | {np.mean(self.subtasks):.2f} | {np.mean(self.successes):.0%} | "
                f"{np.mean(self.returns):.2f} |",
            ]
        )


def make_eval_env(
    env_id: str, skill_space: bool, skills: str | None, render: bool = False, env_kwargs: dict[str, Any] | None = None
) -> tuple[gym.Env, FrameRecorder | None]:
    """The task env as the agent saw it (inside a skill env when it acted in skill space).

    :param env_id: the kitchen task id
    :param skill_space: wrap it in the skill env
    :param skills: the skill checkpoint of the skill env (None: the embedded default)
    :param render: record a frame after every atomic step (the returned recorder)
    :param env_kwargs: the env's keyword arguments, e.g. a ``KitchenTask-v0``'s ``subtasks``
    """
    kwargs = dict(env_kwargs or {})
    if render:
        kwargs.update(render_mode="rgb_array", width=VIDEO_SIZE, height=VIDEO_SIZE)
    env = gym.make(env_id, **kwargs)
    recorder = None
    if render:
        env = recorder = FrameRecorder(env)
    if skill_space:
        env = SkillEnv(env, skills)
    return env, recorder


def evaluate(model, env: gym.Env, episodes: int, seed: int = 0, deterministic: bool = False) -> EvaluationResult:
    """Run ``episodes`` episodes of a model (stochastic actions unless ``deterministic``)."""
    result = EvaluationResult([], [], [])
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        total, done, info = 0.0, False, {}
        while not done:
            action, _ = model.predict(obs, deterministic=deterministic)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            done = terminated or truncated
        result.subtasks.append(int(info.get("subtasks_completed", 0)))
        result.successes.append(bool(info.get("is_success", False)))
        result.returns.append(total)
    return result


def write_video(frames: list[np.ndarray], path: str | os.PathLike, fps: int = 12) -> Path:
    """Write frames as an H.264 MP4 (through imageio's ffmpeg)."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimwrite(path, frames, fps=fps, codec="libx264", macro_block_size=1)
    return path


def task_code(env_id: str) -> str:
    """The paper's short name of a registered task id (or the id itself)."""
    return next((task.code for task in TASKS.values() if task.env_id == env_id), env_id)


def scored_subtasks(env: gym.Env) -> tuple[str, ...]:
    """The ordered subtasks a (wrapped) kitchen task env scores."""
    return tuple(env.get_wrapper_attr("subtasks"))


def task_name(env_id: str, subtasks: tuple[str, ...]) -> str:
    """The task's short name when the subtasks are a registered task's, else the subtask list."""
    registered = next((task for task in TASKS.values() if task.env_id == env_id), None)
    if registered is not None and tuple(registered.subtasks) == tuple(subtasks):
        return registered.code
    return " > ".join(subtasks)
