"""Teachers: the scripted rules and the progress rule on hand-made segments, B-Pref noise, the human teacher."""

import numpy as np
import pytest

from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.feedback.segment import Segment
from sb3_skip.preferences.teachers import (
    TEACHER_NAMES,
    HumanTeacher,
    ScriptedPreferenceTeacher,
    make_teacher,
    subtask_obs_indices,
)

MICROWAVE, KETTLE = 31, slice(32, 39)  # observation entries (qpos 22 and 23-29, + 9)
KETTLE_GOAL = np.array([-0.23, 0.75, 1.62, 0.99, 0.0, 0.0, -0.06])


def seg(microwave, rewards=(0, 0, 0, 0, 0), stages=None, key="e@0", kettle=None):
    """A 5-transition segment whose microwave joint takes the 6 boundary values ``microwave``."""
    boundary = np.zeros((6, 59))
    boundary[:, MICROWAVE] = microwave
    if kettle is not None:
        boundary[:, KETTLE] = kettle
    return Segment(
        key=key,
        episode=key.split("@")[0],
        start=0,
        obs=boundary[:5],
        skills=np.zeros((5, 10)),
        true_rewards=np.asarray(rewards, float),
        last_obs=boundary[5],
        stages=stages or [0] * 6,
    )


def line(first, last):
    return np.linspace(first, last, 6)


def test_the_observation_entries_of_a_subtask():
    np.testing.assert_array_equal(subtask_obs_indices("microwave"), [31])
    np.testing.assert_array_equal(subtask_obs_indices("kettle"), np.arange(32, 39))


def test_rule_1_task_reward_first():
    teacher = ScriptedPreferenceTeacher(["microwave", "kettle"])
    rewarded = seg(line(-0.3, -0.5), rewards=(0, 0, 0, 0, 1), stages=[0, 0, 0, 0, 0, 1])
    # More progress and a later stage, but no reward in the segment:
    later = seg(line(-0.75, -0.75), stages=[1] * 6, kettle=np.linspace(0, 1, 6)[:, None] * KETTLE_GOAL)
    assert teacher.answer(rewarded, later) == 0.0
    assert teacher.answer(later, rewarded) == 1.0
    two = seg(line(0, -0.8), rewards=(0, 0, 1, 0, 1), stages=[0, 0, 0, 1, 1, 2])
    assert teacher.answer(rewarded, two) == 1.0  # the larger sum


def test_rule_2_more_leading_subtasks_done_at_the_last_state():
    teacher = ScriptedPreferenceTeacher(["microwave", "kettle"])
    stage0 = seg(line(0.0, -0.4))  # good microwave progress, still stage 0
    stage1 = seg(line(-0.75, -0.75), stages=[1] * 6)  # microwave done earlier, no progress on the kettle
    assert teacher.answer(stage0, stage1) == 1.0


def test_rule_3_progress_uses_the_first_and_last_states():
    teacher = ScriptedPreferenceTeacher(["microwave"])
    # From -0.1 to -0.5: distance to -0.75 goes 0.65 -> 0.25, progress 0.4 (not 0, as with the last state twice).
    big = seg(line(-0.1, -0.5))
    assert teacher.progress(big) == pytest.approx(0.4)
    # Same last state, but started closer: less progress although it ends in the same place.
    small = seg(line(-0.4, -0.5))
    assert teacher.progress(small) == pytest.approx(0.1)
    assert teacher.answer(small, big) == 1.0 and teacher.answer(big, small) == 0.0
    backwards = seg(line(-0.5, -0.2))
    assert teacher.progress(backwards) == pytest.approx(-0.3)
    assert teacher.answer(backwards, small) == 1.0 and teacher.answer(small, backwards) == 0.0
    # A detour in the middle does not count: only the first and last states do.
    detour = seg([-0.1, -0.7, -0.7, 0.2, 0.3, -0.5])
    assert teacher.progress(detour) == pytest.approx(0.4)
    assert teacher.answer(detour, big) == 0.5  # same first and last states: a tie


def test_progress_is_toward_the_next_unfinished_subtask():
    teacher = ScriptedPreferenceTeacher(["microwave", "kettle"])
    toward_kettle = seg(line(-0.75, -0.75), stages=[1] * 6, kettle=np.linspace(0.5, 1.0, 6)[:, None] * KETTLE_GOAL)
    away = seg(line(-0.75, -0.75), stages=[1] * 6, kettle=np.linspace(1.0, 0.5, 6)[:, None] * KETTLE_GOAL)
    norm = np.linalg.norm(KETTLE_GOAL)
    assert teacher.progress(toward_kettle) == pytest.approx(0.5 * norm)
    assert teacher.progress(away) == pytest.approx(-0.5 * norm)
    assert teacher.answer(away, toward_kettle) == 1.0


def test_the_return_orders_segments_like_the_rules():
    teacher = ScriptedPreferenceTeacher(["microwave", "kettle"])
    ordered = [
        seg(line(0.0, 0.1)),  # stage 0, backwards
        seg(line(0.0, -0.4)),  # stage 0, progress
        seg(line(-0.75, -0.75), stages=[1] * 6),  # stage 1
        seg(line(-0.3, -0.75), rewards=(0, 0, 0, 0, 1), stages=[0, 0, 0, 0, 0, 1]),  # reward
    ]
    returns = [teacher.segment_return(s) for s in ordered]
    assert returns == sorted(returns)
    for i in range(len(ordered)):
        for j in range(i + 1, len(ordered)):
            assert teacher.rational_label(ordered[i], ordered[j]) == 1.0


def test_the_mistake_teacher_flips_about_eps_of_the_answers():
    teacher = make_teacher("mistake", "m", seed=0)
    oracle = make_teacher("oracle", "m")
    rng = np.random.default_rng(0)
    flips = 0
    n = 4000
    for _ in range(n):
        a, b = rng.uniform(-0.7, 0.0, size=2), rng.uniform(-0.7, 0.0, size=2)
        s0, s1 = seg(line(*a)), seg(line(*b))
        flips += teacher.answer(s0, s1) != oracle.answer(s0, s1)
    assert abs(flips / n - 0.1) < 0.015


def test_skip_equal_myopic_and_boltzmann_noise():
    still = seg(line(-0.2, -0.2))
    tiny = seg(line(-0.2, -0.201))
    big = seg(line(0.0, -0.5))
    # Skip: both returns below 10% of the typical return (0.5 here).
    skip = ScriptedPreferenceTeacher("m", eps_skip=0.1, return_scale=0.5)
    assert skip.answer(still, tiny) is None
    assert skip.answer(still, big) == 1.0
    # Equal: returns within 10% of the typical return.
    equal = ScriptedPreferenceTeacher("m", eps_equal=0.1, return_scale=0.5)
    assert equal.answer(still, tiny) == 0.5
    assert equal.answer(still, big) == 1.0
    # Myopic: progress at the end counts more than the same progress at the start.
    early = seg([-0.1, -0.4, -0.4, -0.4, -0.4, -0.4])  # 0.3 in the first transition
    late = seg([-0.1, -0.1, -0.1, -0.1, -0.1, -0.35])  # 0.25 in the last transition
    assert make_teacher("oracle", "m").answer(early, late) == 0.0
    assert make_teacher("myopic", "m").answer(early, late) == 1.0  # 0.9^4 * 0.3 = 0.197 < 0.25
    # Boltzmann: P[seg1] = sigmoid(beta * (R1 - R0)).
    noisy = make_teacher("noisy", "m", seed=1)
    answers = [noisy.answer(still, big) for _ in range(3000)]
    expected = 1 / (1 + np.exp(-(noisy.segment_return(big) - noisy.segment_return(still))))
    assert abs(np.mean(answers) - expected) < 0.03 and 0.55 < expected < 0.7


def test_the_typical_return_is_the_running_mean_of_seen_returns():
    teacher = ScriptedPreferenceTeacher("m", eps_skip=0.5)
    big = seg(line(0.0, -0.5))  # return 0.5
    teacher.answer(big, big)
    assert teacher.typical_return() == pytest.approx(0.5)
    assert teacher.answer(seg(line(-0.2, -0.3)), seg(line(-0.2, -0.25))) is None  # both below 0.5 * (0.5+0.5+0.1+0.05)/4


def test_make_teacher_names_and_errors():
    assert set(TEACHER_NAMES) == {"oracle", "scripted", "mistake", "noisy", "skip", "myopic", "equal", "human"}
    from sb3_skip.cli.main import PREFERENCE_TEACHERS

    assert set(PREFERENCE_TEACHERS) == set(TEACHER_NAMES)
    assert make_teacher("mistake", "mk").eps_mistake == 0.1
    assert make_teacher("noisy", "mk").beta == 1.0
    assert make_teacher("skip", "mk").eps_skip == 0.1
    assert make_teacher("myopic", "mk").gamma == 0.9
    assert make_teacher("equal", "mk").eps_equal == 0.1
    assert make_teacher("scripted", "kbc").subtasks == ("kettle", "bottom burner", "slide cabinet")
    with pytest.raises(ValueError, match=r"Unknown teacher 'bogus'; valid teachers are \['oracle'"):
        make_teacher("bogus", "m")
    with pytest.raises(ValueError, match="needs a preference store"):
        make_teacher("human", "m")
    with pytest.raises(ValueError, match="Unknown kitchen subtask"):
        make_teacher("oracle", ["microwave", "toaster"])
    with pytest.raises(ValueError, match="eps_mistake must be in"):
        ScriptedPreferenceTeacher("m", eps_mistake=1.5)
    teacher = make_teacher("oracle", "m")
    with pytest.raises(ValueError, match="same length"):
        teacher.answer(
            seg(line(0, 0)), Segment("x@0", "x", 0, np.zeros((4, 59)), np.zeros((4, 10)), np.zeros(4), np.zeros(59), np.zeros(5))
        )
    small = Segment("x@0", "x", 0, np.zeros((5, 8)), np.zeros((5, 2)), np.zeros(5), np.zeros(8), np.zeros(6))
    with pytest.raises(ValueError, match="59-dim kitchen state"):
        teacher.answer(small, small)


def test_the_teacher_state_round_trips():
    a = make_teacher("mistake", "m", seed=3)
    s0, s1 = seg(line(0, -0.1)), seg(line(0, -0.2))
    for _ in range(10):
        a.answer(s0, s1)
    b = make_teacher("mistake", "m", seed=99)
    b.load_state_dict(a.state_dict())
    assert [a.answer(s0, s1) for _ in range(50)] == [b.answer(s0, s1) for _ in range(50)]


def test_the_human_teacher_posts_queries_and_never_blocks(tmp_path):
    store = PreferenceStore(tmp_path / "prefs.db")
    teacher = make_teacher("human", "m", store=store, run="r")
    assert isinstance(teacher, HumanTeacher) and teacher.asynchronous
    s0, s1, s2 = seg(line(0, -0.1), key="e@0"), seg(line(0, -0.2), key="e@1"), seg(line(0, -0.3), key="e@2")
    assert teacher.answer(s0, s1, priority=0.9) is None  # posted, nobody has answered
    assert teacher.answer(s1, s2, priority=0.1) is None
    assert teacher.collect() == []
    open_queries = store.open_queries(task="microwave")
    assert [q.priority for q in open_queries] == [0.9, 0.1]
    store.answer(open_queries[0].id, 1.0, annotator="alice")  # the labelling app
    late = teacher.collect()
    assert len(late) == 1 and late[0].label == 1.0 and late[0].seg1.key == "e@1"
    assert teacher.collect() == []  # each answer is used once
    assert teacher.answer(s0, s1) is None  # re-posting the answered pair: no new query, no second use
    assert len(store) == 2 and [q.id for q in store.open_queries()] == [open_queries[1].id]
    restored = HumanTeacher(store, "r", "microwave")
    restored.load_state_dict(teacher.state_dict())
    store.answer(open_queries[1].id, None, annotator="alice")  # skipped
    assert [(a.query_id, a.label) for a in restored.collect()] == [(open_queries[1].id, None)]


def kitchen_segment(env, actions_per_skill, key="e@0"):
    """A 5-skill segment recorded in the real kitchen: observations (noisy) and simulator qpos."""
    obs, _ = env.reset(seed=int(key.split("@")[1]) if "@" in key else 0)
    boundary, qpos = [obs], [env.qpos.copy()]
    for action in actions_per_skill:
        for _ in range(10):
            obs, *_ = env.step(action)
        boundary.append(obs)
        qpos.append(env.qpos.copy())
    boundary = np.asarray(boundary)
    return Segment(
        key=key,
        episode=key.split("@")[0],
        start=0,
        obs=boundary[:5],
        skills=np.zeros((5, 10)),
        true_rewards=np.zeros(5),
        last_obs=boundary[5],
        stages=[0] * 6,
        qpos=np.asarray(qpos),
    )


def test_idle_kitchen_segments_are_equal_for_the_scripted_teacher():
    """The kitchen's observation noise must not decide between segments that leave the kettle alone."""
    from sb3_skip.envs.kitchen import KitchenTaskEnv

    env = KitchenTaskEnv(["kettle"])
    rng = np.random.default_rng(0)
    # Small arm motions far from the kettle: the kettle is untouched in both segments.
    idle = [kitchen_segment(env, rng.uniform(-0.2, 0.2, size=(5, 9)), key=f"e{i}@{i}") for i in range(6)]
    teacher = make_teacher("scripted", "k")
    observed = ScriptedPreferenceTeacher("k", progress_tolerance=0.0)
    labels, noise_decided = [], 0
    for a, b in zip(idle[::2], idle[1::2]):
        labels.append(teacher.answer(a, b))
        # The observations alone differ (noise) where the simulator's kettle did not move.
        a_obs, b_obs = (Segment(**{**vars(s), "qpos": None}) for s in (a, b))
        noise_decided += observed.answer(a_obs, b_obs) != 0.5
    assert labels == [0.5] * 3
    assert noise_decided == 3  # without the noise-free state and the tolerance: coin flips


def test_a_two_centimetre_difference_of_progress_is_decisive_and_noise_still_flips():
    def with_qpos(kettle_x_end, key):
        qpos = np.zeros((6, 30))
        qpos[:, 23:30] = KETTLE_GOAL
        qpos[:, 23] = np.linspace(start, kettle_x_end, 6)  # only x is off the goal: distance = |x - goal x|
        return Segment(
            key=key,
            episode=key,
            start=0,
            obs=np.zeros((5, 59)),
            skills=np.zeros((5, 10)),
            true_rewards=np.zeros(5),
            last_obs=np.zeros(59),
            stages=[0] * 6,
            qpos=qpos,
        )

    start = KETTLE_GOAL[0] + 0.2
    toward = with_qpos(start - 0.02, "a")  # 2 cm toward the goal
    still = with_qpos(start, "b")
    assert make_teacher("scripted", "k").answer(still, toward) == 1.0
    assert make_teacher("scripted", "k").answer(toward, still) == 0.0
    assert make_teacher("scripted", "k").answer(still, with_qpos(start - 0.005, "c")) == 0.5
    mistake = make_teacher("mistake", "k", seed=0, eps_mistake=0.3)
    answers = np.array([mistake.answer(still, toward) for _ in range(2000)])
    assert abs((answers == 0.0).mean() - 0.3) < 0.03
    assert all(mistake.answer(still, with_qpos(start - 0.005, "c")) == 0.5 for _ in range(50))  # ties are not flipped


def test_the_approach_rule_prefers_the_gripper_that_reached_for_the_next_handle():
    """Rule 4 decides pairs that rules 1-3 tie, by the gripper's approach measured in the simulator itself."""
    from sb3_skip.envs.kitchen import KitchenTaskEnv

    env = KitchenTaskEnv(["kettle"])
    unwrapped = env.unwrapped

    def gripper_to_kettle():
        return np.linalg.norm(unwrapped.data.site("kettle_site").xpos - unwrapped.data.site("end_effector").xpos)

    # One arm joint moved one way and the other (joint 4 bends the elbow): toward the kettle and away,
    # without touching it.
    segments, reached = [], []
    for sign in (+1.0, -1.0):
        action = np.zeros(9)
        action[3] = 0.1 * sign
        env.reset(seed=0)
        before = gripper_to_kettle()
        segments.append(kitchen_segment(env, [action] * 5, key=f"{sign}@0"))
        reached.append(before - gripper_to_kettle())
    assert abs(reached[0] - reached[1]) > 0.05  # the two motions differ by more than 5 cm of approach
    nearer = int(np.argmax(reached))
    paper = make_teacher("scripted", "k")
    approach = make_teacher("scripted", "k", approach_tolerance=0.02)
    assert paper.answer(*segments) == 0.5  # the kettle's joints did not move: SkiP's rules tie
    assert approach.answer(*segments) == float(nearer)
    assert approach.answer(*segments[::-1]) == float(1 - nearer)
    # (to 0.1 mm: MuJoCo computes site positions before the last physics step of each env step)
    assert approach.approach(segments[nearer]) == pytest.approx(reached[nearer], abs=1e-4)
    # The teacher pickles after use (its MuJoCo data is rebuilt on demand) and answers the same.
    import pickle

    assert pickle.loads(pickle.dumps(approach)).answer(*segments) == float(nearer)
    # Below the tolerance it is still a tie, and rule 3 (the kettle's joints) still comes first.
    assert make_teacher("scripted", "k", approach_tolerance=1.0).answer(*segments) == 0.5
    moved = Segment(**{**vars(segments[1 - nearer]), "qpos": segments[1 - nearer].qpos.copy()})
    moved.qpos[-1, 24] += 0.05  # the kettle 5 cm along y, toward its goal (0.75; it starts at 0.35)
    assert approach.answer(segments[nearer], moved) == 1.0
    # Without the simulator's joint positions the rule cannot be read: a clear error, not a coin flip.
    with pytest.raises(ValueError, match="joint positions"):
        approach.answer(*(Segment(**{**vars(s), "qpos": None}) for s in segments))
    with pytest.raises(ValueError, match="approach_tolerance"):
        ScriptedPreferenceTeacher("k", approach_tolerance=-0.1)
