"""The teacher protocol: the trajectory, preference and stage teachers are all asked through answer_batch."""

from types import SimpleNamespace

import numpy as np
import pytest

from sb3_skip.feedback import Episode, PreferenceStore, Segment, SourceTeacher, StateQuery, TrajectoryLabelStore
from sb3_skip.feedback.teacher import Teacher
from sb3_skip.preferences.query import Query
from sb3_skip.preferences.sparse_reward import ScriptedStageTeacher
from sb3_skip.preferences.teachers import HumanTeacher, LateAnswer, ScriptedPreferenceTeacher, make_teacher

MICROWAVE = 31  # observation entry of the microwave joint


def seg(key, microwave_end):
    """A 5-skill kitchen segment whose microwave joint moves from 0 to ``microwave_end``."""
    boundary = np.zeros((6, 59))
    boundary[:, MICROWAVE] = np.linspace(0, microwave_end, 6)
    episode, start = key.split("@")
    return Segment(
        key=key,
        episode=episode,
        start=int(start),
        obs=boundary[:5],
        skills=np.zeros((5, 10)),
        true_rewards=np.zeros(5),
        last_obs=boundary[5],
        stages=[0] * 6,
    )


def queries():
    return [Query(seg("e@0", -0.1), seg("e@1", -0.5), 0.9), Query(seg("e@2", -0.4), seg("e@3", 0.0), 0.1)]


def test_every_kind_of_teacher_is_a_teacher(tmp_path):
    teachers = [
        SourceTeacher(),
        ScriptedPreferenceTeacher("m"),
        HumanTeacher(PreferenceStore(tmp_path / "prefs.db"), run="r", task="microwave"),
        ScriptedStageTeacher(),
    ]
    for teacher in teachers:
        assert isinstance(teacher, Teacher) and isinstance(teacher.name, str) and isinstance(teacher.asynchronous, bool)
    assert [t.asynchronous for t in teachers] == [False, False, True, False]
    with pytest.raises(TypeError, match="abstract"):
        Teacher()


def test_the_trajectory_teacher_answers_a_batch_and_labels_a_fraction_through_it(tmp_path):
    trajectories = [SimpleNamespace(source=source) for source in ("expert", "random", "expert")]
    assert SourceTeacher().answer_batch(trajectories) == ["structured", "noisy", "structured"]

    class Dataset:
        episode_ids = ["d:0", "d:1", "d:2", "d:3"]
        episodes = dict(zip(episode_ids, [SimpleNamespace(source=s) for s in ("expert", "random", "expert", "random")]))

        def __len__(self):
            return len(self.episode_ids)

        def get(self, episode_id):
            return self.episodes[episode_id]

    store = TrajectoryLabelStore(tmp_path / "labels.db")
    labelled = SourceTeacher().label_fraction(Dataset(), store, fraction=1.0, seed=0)
    assert labelled == Dataset.episode_ids
    assert store.labels() == {"d:0": "structured", "d:1": "noisy", "d:2": "structured", "d:3": "noisy"}
    assert {store.get(i)[1] for i in labelled} == {"simulated-source"}


def test_a_scripted_preference_teacher_answers_a_batch_as_it_answers_one_by_one():
    batch = make_teacher("mistake", "m", seed=3).answer_batch(queries() * 10)
    one_by_one = make_teacher("mistake", "m", seed=3)
    assert batch == [one_by_one.answer(q.seg0, q.seg1, priority=q.score) for q in queries() * 10]
    assert ScriptedPreferenceTeacher("m").answer_batch(queries()) == [1.0, 0.0]  # more microwave progress wins


def test_the_human_teacher_posts_a_batch_with_its_priorities_and_collects_the_answers_later(tmp_path):
    store = PreferenceStore(tmp_path / "prefs.db")
    teacher = HumanTeacher(store, run="r", task="microwave")
    assert teacher.answer_batch(queries()) == [None, None]  # posted; nobody has answered yet
    posted = store.open_queries(run="r")
    assert [q.priority for q in posted] == [0.9, 0.1]
    store.answer(posted[1].id, 0.5, annotator="alice")
    late = teacher.collect()
    assert all(isinstance(a, LateAnswer) for a in late)
    assert [(a.query_id, a.seg0.key, a.seg1.key, a.label) for a in late] == [(posted[1].id, "e@2", "e@3", 0.5)]


def test_the_stage_teacher_answers_a_batch_with_the_true_stages():
    episode = Episode(
        id="e",
        boundary_obs=np.zeros((4, 59), dtype=np.float32),
        skills=np.zeros((3, 10), dtype=np.float32),
        true_rewards=np.zeros(3),
        stages=np.array([0, 0, 1, 2]),
    )
    teacher = ScriptedStageTeacher()
    assert teacher.answer_batch([StateQuery.from_episode(episode, i) for i in (3, 0, 2)]) == [2, 0, 1]
    assert teacher.collect() == [] and teacher.state_dict() == {}
    teacher.load_state_dict({})
