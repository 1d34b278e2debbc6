"""Scripted experts: each recipe completes its subtask, chains continue from where the arm is."""

import numpy as np
import pytest

from sb3_skip.envs import SUBTASKS, KitchenTaskEnv
from sb3_skip.experts import (
    BLOCKED_ORDERS,
    CHAINED_SUCCESSOR_WEIGHTS,
    HELD_OUT_SEQUENCES,
    ExpertStyle,
    contains_sequence,
    rollout_expert,
    sample_subtask_sequence,
)
from sb3_skip.experts.ik import UNSMOOTHED_GAINS, ArmController, ControllerGains, frame, rotation_error
from sb3_skip.experts.motion import PACES


@pytest.fixture(scope="module")
def env():
    env = KitchenTaskEnv(SUBTASKS)
    yield env
    env.close()


def test_rotation_error_is_the_axis_angle_between_frames():
    a = frame(np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    angle = 0.4
    c, s = np.cos(angle), np.sin(angle)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    np.testing.assert_allclose(rotation_error(rz @ a, a), [0, 0, angle], atol=1e-9)
    np.testing.assert_allclose(rotation_error(a, a), 0.0, atol=1e-9)


def test_controller_reaches_a_cartesian_target(env):
    env.reset(seed=0)
    kitchen = env.unwrapped
    arm = ArmController(kitchen.model, kitchen.data, kitchen.robot_env.dt)
    target, rot = arm.position + np.array([-0.1, 0.15, -0.05]), arm.rotation
    for _ in range(40):
        env.step(arm.action(target, rot, grip=1.0))
    assert np.linalg.norm(arm.position - target) < 0.01


def _arm_commands_to(env, gains: ControllerGains, steps: int = 30) -> np.ndarray:
    env.reset(seed=0)
    kitchen = env.unwrapped
    arm = ArmController(kitchen.model, kitchen.data, kitchen.robot_env.dt, gains)
    target, rot = arm.position + np.array([-0.25, 0.2, -0.1]), arm.rotation
    commands = []
    for _ in range(steps):
        action = arm.action(target, rot, grip=1.0)
        commands.append(action[:7])
        env.step(action)
    return np.asarray(commands)


def test_controller_commands_are_smooth_and_unsaturated(env):
    # A long move from rest: the default gains ramp up and keep the command's direction within
    # 0.9; without them the first step jumps to the clip and entries saturate.
    smooth = _arm_commands_to(env, ControllerGains())
    abrupt = _arm_commands_to(env, UNSMOOTHED_GAINS)
    assert np.abs(smooth).max() <= 0.9 + 1e-6
    assert np.abs(abrupt).max() >= 0.99
    assert np.abs(smooth[0]).max() < 0.3 and np.abs(abrupt[0]).max() >= 0.99
    assert np.abs(np.diff(smooth, axis=0)).max() < np.abs(np.diff(abrupt, axis=0)).max()


@pytest.mark.parametrize("subtask", ["light switch", "slide cabinet", "microwave"])
def test_recipe_completes_its_subtask_with_noise(env, subtask):
    record = rollout_expert(env, [subtask], seed=3, action_noise=0.1)
    assert record.subtasks_completed == [subtask]
    assert record.rewards.sum() == 1
    assert np.abs(record.actions).max() <= 1.0


def test_chained_demonstration_completes_in_order(env):
    subtasks = ["light switch", "kettle", "top burner"]
    record = rollout_expert(env, subtasks, seed=1, action_noise=0.05)
    assert record.subtasks_completed == subtasks
    assert record.source == "expert" and record.subtasks_attempted == subtasks
    assert len(record.observations) == len(record.actions) + 1 == len(record.qpos)


def test_a_brisk_pace_does_task_kb_within_its_horizon(env):
    # Steady: the rest posture before the burner; kettle -> bottom burner takes longer than kb's 200 steps.
    # Brisk goes straight on, and both subtasks count within the horizon.
    from sb3_skip.benchmark.fidelity import first_done_step

    subtasks = ["kettle", "bottom burner"]
    steady = rollout_expert(env, subtasks, seed=7003, action_noise=0.05)
    brisk = rollout_expert(env, subtasks, seed=7003, action_noise=0.05, pace="brisk")
    assert steady.subtasks_completed[:2] == brisk.subtasks_completed[:2] == subtasks
    assert first_done_step(steady, "bottom burner") > 200 >= first_done_step(brisk, "bottom burner")
    # The same demonstration until the kettle's recipe ends: the pace acts between subtasks only.
    n = first_done_step(steady, "kettle")
    np.testing.assert_array_equal(steady.actions[:n], brisk.actions[:n])
    with pytest.raises(ValueError, match="Unknown pace 'fast'"):
        rollout_expert(env, subtasks, seed=0, pace="fast")


def test_the_full_descent_pace_is_brisk_between_subtasks_and_steady_on_a_knob(env):
    from sb3_skip.benchmark.fidelity import first_done_step

    # One burner from the start state: the steady pace's demonstration, not the brisk one's.
    burner = {pace: rollout_expert(env, ["bottom burner"], seed=7003, action_noise=0.05, pace=pace) for pace in PACES}
    assert all(r.subtasks_completed[:1] == ["bottom burner"] for r in burner.values())
    np.testing.assert_array_equal(burner["brisk-full-descent"].actions, burner["steady"].actions)
    n = min(len(burner["brisk"].actions), len(burner["steady"].actions))
    assert not np.array_equal(burner["brisk"].actions[:n], burner["steady"].actions[:n])
    # Between subtasks it goes on as brisk does: kb within its horizon.
    kb = rollout_expert(env, ["kettle", "bottom burner"], seed=7003, action_noise=0.05, pace="brisk-full-descent")
    assert kb.subtasks_completed[:2] == ["kettle", "bottom burner"] and first_done_step(kb, "bottom burner") <= 200


def test_styles_make_demonstrations_differ(env):
    plain = rollout_expert(env, ["slide cabinet"], seed=0, style=ExpertStyle())
    styled = rollout_expert(env, ["slide cabinet"], seed=5)
    assert "slide cabinet" in plain.subtasks_completed and "slide cabinet" in styled.subtasks_completed
    n = min(len(plain), len(styled))
    assert np.abs(plain.actions[:n] - styled.actions[:n]).mean() > 0.05


def test_sampled_sequences_avoid_the_evaluation_sequences():
    rng = np.random.default_rng(0)
    sequences = [sample_subtask_sequence(rng) for _ in range(2000)]
    assert {len(s) for s in sequences} == {3, 4}
    assert all(len(set(s)) == len(s) and set(s) <= set(SUBTASKS) for s in sequences)
    assert not any(contains_sequence(s, held) for s in sequences for held in HELD_OUT_SEQUENCES)
    for a, b in BLOCKED_ORDERS:
        assert not any(a in s and b in s and s.index(a) < s.index(b) for s in sequences)
    # Multi-modal: many distinct orders, every subtask first sometimes, mostly microwave or kettle.
    assert len({tuple(s) for s in sequences}) > 300
    assert {s[0] for s in sequences} == set(SUBTASKS)
    firsts = [s[0] for s in sequences]
    assert 0.38 < firsts.count("microwave") / len(firsts) < 0.52
    assert 0.28 < firsts.count("kettle") / len(firsts) < 0.42


def test_first_subtask_weights():
    rng = np.random.default_rng(0)
    only_kettle = [sample_subtask_sequence(rng, first_weights={"kettle": 1.0}) for _ in range(200)]
    assert all(s[0] == "kettle" for s in only_kettle)
    uniform = [sample_subtask_sequence(rng, first_weights=None)[0] for _ in range(2000)]
    # Roughly uniform (hinge first is rarer: hinge before slide is a blocked order).
    assert all(0.08 < uniform.count(name) / 2000 < 0.2 for name in SUBTASKS)
    with pytest.raises(ValueError, match="Valid subtasks"):
        sample_subtask_sequence(rng, first_weights={"oven": 1.0})


def _successor_share(sequences, a, b):
    pairs = [(x, y) for s in sequences for x, y in zip(s, s[1:]) if x == a]
    return sum(y == b for _, y in pairs) / len(pairs)


def test_chained_ordering_favours_the_evaluation_transitions():
    rng = np.random.default_rng(0)
    uniform = [sample_subtask_sequence(rng) for _ in range(3000)]
    chained = [sample_subtask_sequence(rng, successor_weights=CHAINED_SUCCESSOR_WEIGHTS) for _ in range(3000)]
    # Uniform: about 1 in 6 after the microwave; chained: about half (5 of 10 when six remain).
    assert _successor_share(uniform, "microwave", "kettle") < 0.2
    assert 0.38 < _successor_share(chained, "microwave", "kettle") < 0.52
    for a, b in (("kettle", "bottom burner"), ("bottom burner", "slide cabinet")):
        assert _successor_share(chained, a, b) > 1.3 * _successor_share(uniform, a, b)
    # The held-out sequences and blocked orders hold, the first subtask's weights too.
    assert not any(contains_sequence(s, held) for s in chained for held in HELD_OUT_SEQUENCES)
    for a, b in BLOCKED_ORDERS:
        assert not any(a in s and b in s and s.index(a) < s.index(b) for s in chained)
    assert {len(s) for s in chained} == {3, 4} and all(len(set(s)) == len(s) for s in chained)
    assert 0.38 < [s[0] for s in chained].count("microwave") / len(chained) < 0.52
    # No successor weights: the draws of datasets collected before the option (the same stream).
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    assert [sample_subtask_sequence(a) for _ in range(50)] == [
        sample_subtask_sequence(b, successor_weights=None) for _ in range(50)
    ]


def test_a_zero_successor_weight_never_follows():
    rng = np.random.default_rng(0)
    sequences = [sample_subtask_sequence(rng, successor_weights={"microwave": {"kettle": 0.0}}) for _ in range(500)]
    assert not any(contains_sequence(s, ["microwave", "kettle"]) for s in sequences)
    assert sum(s[0] == "microwave" for s in sequences) > 150  # drawn again after the microwave, not dropped
    nothing_follows = {name: dict.fromkeys(SUBTASKS, 0.0) for name in SUBTASKS}
    with pytest.raises(RuntimeError, match="Could not draw"):
        sample_subtask_sequence(rng, successor_weights=nothing_follows)


def test_bad_subtask_weights_are_refused():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="Valid subtasks"):
        sample_subtask_sequence(rng, successor_weights={"microwave": {"oven": 2.0}})
    with pytest.raises(ValueError, match="Valid subtasks"):
        sample_subtask_sequence(rng, successor_weights={"oven": {"kettle": 2.0}})
    with pytest.raises(ValueError, match="finite and >= 0"):
        sample_subtask_sequence(rng, first_weights={"kettle": -1.0})
    with pytest.raises(ValueError, match="finite and >= 0"):
        sample_subtask_sequence(rng, successor_weights={"kettle": {"microwave": float("nan")}})


def test_contains_sequence():
    assert contains_sequence(["a", "m", "k", "b"], ["m", "k", "b"])
    assert not contains_sequence(["m", "a", "k", "b"], ["m", "k", "b"])
