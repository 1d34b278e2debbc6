"""The kitchen task envs: Gymnasium API, horizons, D4RL's prefix rule, subtask validation, rendering."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sb3_skip  # noqa: F401  (registers the task ids)
from sb3_skip.envs.kitchen import (
    NV,
    SUBTASK_GOALS,
    SUBTASK_QPOS_INDICES,
    TASKS,
    is_subtask_done,
    make_kitchen_task,
    ordered_progress,
    validate_subtasks,
)

HORIZONS = {"m": 100, "k": 100, "mk": 200, "kb": 200, "mkb": 280, "kbc": 280}
NO_NOISE = {"robot_noise_ratio": 0.0, "object_noise_ratio": 0.0}
ZERO_ACTION = np.zeros(9)
MICROWAVE_KETTLE = ("microwave", "kettle")


def _check_env(env: gym.Env) -> None:
    with warnings.catch_warnings():
        # The checker warns about the wrapper stack and the unbounded Box; neither is an error.
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    env.close()


def _at_goal(qpos: np.ndarray, *subtasks: str) -> np.ndarray:
    """A copy of qpos with the given subtasks' joints set to their goal values."""
    qpos = qpos.copy()
    for name in subtasks:
        qpos[SUBTASK_QPOS_INDICES[name]] = SUBTASK_GOALS[name]
    return qpos


def _set_state_before_step(env: gym.Env, qpos: np.ndarray) -> None:
    """Place objects between steps, at rest; a zero action then leaves them (nearly) there."""
    env.unwrapped.robot_env.set_state(qpos, np.zeros(NV))


@pytest.fixture
def mk_env():
    env = gym.make("KitchenMicrowaveKettle-v0", **NO_NOISE)
    yield env
    env.close()


@pytest.mark.parametrize("code", sorted(TASKS))
def test_registered_tasks_pass_check_env(code):
    _check_env(gym.make(TASKS[code].env_id))


def test_custom_task_passes_check_env():
    env = make_kitchen_task(["light switch", "hinge cabinet"])
    assert env.get_wrapper_attr("subtasks") == ("light switch", "hinge cabinet")
    assert isinstance(env, gym.wrappers.TimeLimit) and env._max_episode_steps == 280  # custom default
    _check_env(env)


@pytest.mark.parametrize("code", sorted(TASKS))
def test_horizon_is_the_specs_max_episode_steps(code):
    task = TASKS[code]
    assert task.horizon == HORIZONS[code]
    assert gym.spec(task.env_id).max_episode_steps == HORIZONS[code]


def test_episode_truncates_at_the_horizon():
    env = gym.make("KitchenMicrowave-v0", **NO_NOISE)
    env.reset(seed=0)
    for step in range(1, HORIZONS["m"] + 1):
        _, _, terminated, truncated, _ = env.step(ZERO_ACTION)
        assert not terminated
        assert truncated == (step == HORIZONS["m"])
    env.close()


def test_ordered_progress_applies_the_prefix_rule(mk_env):
    mk_env.reset(seed=0)
    start = mk_env.unwrapped.data.qpos.copy()
    assert ordered_progress(start, MICROWAVE_KETTLE) == 0
    # The kettle alone is not a prefix of (microwave, kettle): nothing counts.
    assert ordered_progress(_at_goal(start, "kettle"), MICROWAVE_KETTLE) == 0
    assert ordered_progress(_at_goal(start, "microwave"), MICROWAVE_KETTLE) == 1
    assert ordered_progress(_at_goal(start, "microwave", "kettle"), MICROWAVE_KETTLE) == 2
    # Subtasks before `start` are taken as done.
    assert ordered_progress(_at_goal(start, "kettle"), MICROWAVE_KETTLE, start=1) == 2


def test_kettle_first_scores_only_once_the_microwave_opens(mk_env):
    mk_env.reset(seed=0)
    kettle_done = _at_goal(mk_env.unwrapped.data.qpos, "kettle")
    _, info = mk_env.reset(seed=0, options={"qpos": kettle_done})
    assert info["subtasks_completed"] == 0

    _, reward, terminated, _, info = mk_env.step(ZERO_ACTION)
    assert is_subtask_done(mk_env.unwrapped.data.qpos, "kettle")  # it stayed on its burner
    assert reward == 0 and info["subtasks_completed"] == 0 and not terminated

    both_done = mk_env.unwrapped.data.qpos.copy()
    both_done[22] = -0.75  # open the microwave
    _set_state_before_step(mk_env, both_done)
    _, reward, terminated, _, info = mk_env.step(ZERO_ACTION)
    # Opening the microwave completes the prefix, and the kettle already at its goal counts too.
    assert reward == 2
    assert info["subtasks_completed"] == 2
    assert info["step_completions"] == list(MICROWAVE_KETTLE)
    assert info["is_success"] and terminated


def test_microwave_then_kettle_scores_one_each(mk_env):
    mk_env.reset(seed=0)
    _set_state_before_step(mk_env, _at_goal(mk_env.unwrapped.data.qpos, "microwave"))
    _, first_reward, terminated, _, info = mk_env.step(ZERO_ACTION)
    assert first_reward == 1 and info["subtasks_completed"] == 1
    assert not terminated and not info["is_success"]

    _set_state_before_step(mk_env, _at_goal(mk_env.unwrapped.data.qpos, "kettle"))
    _, second_reward, terminated, _, info = mk_env.step(ZERO_ACTION)
    assert second_reward == 1 and info["step_completions"] == ["kettle"]
    assert first_reward + second_reward == 2
    assert info["subtasks_completed"] == 2 and info["is_success"] and terminated


@pytest.mark.parametrize(
    "build",
    [
        lambda: validate_subtasks(["microwave", "toaster"]),
        lambda: make_kitchen_task(["toaster"]),
        lambda: gym.make("KitchenTask-v0", subtasks=["kettle", "toaster"]),
    ],
    ids=["validate_subtasks", "make_kitchen_task", "gym.make"],
)
def test_unknown_subtask_lists_the_valid_ones(build):
    with pytest.raises(ValueError, match="valid subtasks") as error:
        build()
    assert "toaster" in str(error.value) and "microwave" in str(error.value)


def test_rgb_array_render_returns_an_image():
    env = make_kitchen_task("m", render_mode="rgb_array", width=64, height=48)
    quality = env.unwrapped.model.vis.quality
    # Software EGL is slow with shadows and multisampling, and they do not matter here.
    quality.shadowsize, quality.offsamples = 0, 0
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as error:  # noqa: BLE001  (any failure to create an EGL context)
        env.close()
        pytest.skip(f"EGL rendering unavailable: {error!r}")
    env.close()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # not a blank image


def test_importing_the_kitchen_does_not_print_the_adroit_notice():
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-c", "import sb3_skip.envs.kitchen"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "AdroitHand" not in result.stderr and "AdroitHand" not in result.stdout


@pytest.mark.slow
def test_the_public_api_is_lazy():
    import subprocess
    import sys

    code = (
        "import sys, sb3_skip; assert 'torch' not in sys.modules, 'import sb3_skip imported torch'; "
        "from sb3_skip import PriorSAC, SkillEnv, make_kitchen_task; "
        "from sb3_skip.algos import PriorSAC as P; assert PriorSAC is P; print('ok')"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr[-2000:]
