"""The feedback stores: preference queries with their segments, answers, no repeated questions, a killed
writer; the state queries of the sparse-reward ablation; one SQLite base under all of them."""

import signal
import sqlite3
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from sb3_skip.feedback import SQLiteStore, TrajectoryLabelStore
from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.feedback.segment import Episode, Segment
from sb3_skip.feedback.state_store import StateQuery, StateQueryStore
from sb3_skip.preferences.segments import kitchen_sim_state_from_obs


def seg(key, seed=0, full=False):
    rng = np.random.default_rng(seed)
    extra = {}
    if full:
        extra = {
            "states": rng.normal(size=(51, 59)).astype(np.float32),
            "qpos": rng.normal(size=(6, 30)),
            "qvel": rng.normal(size=(6, 29)),
        }
    return Segment(
        key=key,
        episode=key.split("@")[0],
        start=int(key.split("@")[1]),
        obs=rng.normal(size=(5, 59)),
        skills=rng.uniform(-1, 1, (5, 10)),
        true_rewards=[0, 0, 1, 0, 0],
        last_obs=rng.normal(size=59),
        stages=[0, 0, 0, 1, 1, 1],
        **extra,
    )


def test_segments_round_trip_with_what_a_labelling_app_needs():
    segment = seg("a@3", full=True)
    copy = Segment.from_bytes(segment.to_bytes())
    assert (copy.key, copy.episode, copy.start) == ("a@3", "a", 3)
    for name in ("obs", "skills", "true_rewards", "last_obs", "stages", "states", "qpos", "qvel"):
        np.testing.assert_array_equal(getattr(copy, name), getattr(segment, name))
    qpos, qvel = kitchen_sim_state_from_obs(segment.states)
    assert qpos.shape == (51, 30) and qvel.shape == (51, 29)
    np.testing.assert_array_equal(qpos[:, 9:], segment.states[:, 18:39])  # object joints
    assert Segment.from_bytes(seg("b@0").to_bytes()).states is None


def test_queries_answers_priorities_and_no_second_asking(tmp_path):
    store = PreferenceStore(tmp_path / "p.db")
    a, b, c = seg("e@0", 0), seg("e@1", 1), seg("e@2", 2)
    q1 = store.post("run", "KitchenMicrowave-v0", a, b, priority=0.2)
    q2 = store.post("run", "KitchenMicrowave-v0", b, c, priority=0.7, meta={"session": 3})
    assert store.post("run", "KitchenMicrowave-v0", a, b) == q1  # the same pair is one query
    assert store.post("other-run", "KitchenMicrowave-v0", a, b) != q1
    assert [q.id for q in store.open_queries(run="run")] == [q2, q1]  # highest priority first
    stored = store.get(q2)
    assert stored.meta["session"] == 3 and stored.meta["seg1"] == "e@2" and stored.status == "open"
    np.testing.assert_array_equal(stored.seg1.obs, c.obs)
    store.answer(q2, 0.5, annotator="bob")
    assert store.get(q2).label == 0.5 and store.get_answer(q2).annotator == "bob"
    with pytest.raises(ValueError, match="already answered; it is not asked again"):
        store.answer(q2, 1.0, annotator="carol")
    with pytest.raises(ValueError, match="label must be one of"):
        store.answer(q1, 2, annotator="bob")
    with pytest.raises(ValueError, match="No preference query with id 999"):
        store.answer(999, 1.0, annotator="bob")
    assert [q.id for q in store.open_queries(run="run")] == [q1]
    store.answer(q1, None, annotator="bob")  # skipped: not asked again either
    assert store.open_queries(run="run") == [] and store.counts("run") == {"open": 0, "answered": 1, "skipped": 1}
    # A simulated teacher's query and answer in one transaction; a repeated pair keeps its first answer.
    q3 = store.record("run", "KitchenMicrowave-v0", c, a, 1.0, annotator="scripted")
    assert store.record("run", "KitchenMicrowave-v0", c, a, 0.0, annotator="scripted") == q3
    assert store.get(q3).label == 1.0
    assert [q.id for q in store.answered_queries("run", exclude=[q1])] == [q2, q3]


WRITER = textwrap.dedent("""
    import sys
    import numpy as np
    from sb3_skip.feedback.preference_store import PreferenceStore
    from sb3_skip.feedback.segment import Segment

    store = PreferenceStore(sys.argv[1])
    rng = np.random.default_rng(0)
    i = 0
    while True:
        segs = [Segment(key=f"e{i}@{k}", episode=f"e{i}", start=k, obs=rng.normal(size=(5, 59)),
                        skills=rng.normal(size=(5, 10)), true_rewards=np.zeros(5), last_obs=rng.normal(size=59),
                        stages=np.zeros(6), states=rng.normal(size=(51, 59))) for k in range(2)]
        query_id = store.record("run", "task", segs[0], segs[1], float(i % 2), annotator="scripted")
        print(query_id, flush=True)
        i += 1
""")


@pytest.mark.timeout(120)
def test_the_store_survives_a_killed_writer(tmp_path):
    path = tmp_path / "prefs.db"
    script = tmp_path / "writer.py"
    script.write_text(WRITER)
    process = subprocess.Popen([sys.executable, str(script), str(path)], stdout=subprocess.PIPE, text=True)
    committed = []
    try:
        while len(committed) < 30:
            line = process.stdout.readline()
            assert line, "the writer stopped early"
            committed.append(int(line))
    finally:
        process.send_signal(signal.SIGKILL)  # mid-run, possibly inside a transaction
        process.wait(timeout=30)
    assert process.returncode == -signal.SIGKILL
    with sqlite3.connect(path) as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    store = PreferenceStore(path)
    answered = {q.id: q for q in store.answered_queries("run")}
    assert set(committed) <= set(answered)  # every committed query and its answer is there
    assert store.counts("run")["open"] == 0  # no query without its answer (one transaction each)
    for query_id in committed:
        assert answered[query_id].label == float((query_id - 1) % 2)
        assert answered[query_id].seg0.states.shape == (51, 59)
    new = store.record("run", "task", seg("z@0"), seg("z@1", 1), 1.0, annotator="scripted")  # still writable
    assert new > max(committed)


def test_malformed_segments_are_refused():
    with pytest.raises(ValueError, match=r"stages must have shape \(6,\)"):
        Segment("a@0", "a", 0, np.zeros((5, 59)), np.zeros((5, 10)), np.zeros(5), np.zeros(59), np.zeros(5))
    with pytest.raises(ValueError, match="true_rewards"):
        Segment("a@0", "a", 0, np.zeros((5, 59)), np.zeros((4, 10)), np.zeros(5), np.zeros(59), np.zeros(6))
    with pytest.raises(ValueError, match="last_obs must have shape"):
        Segment("a@0", "a", 0, np.zeros((5, 59)), np.zeros((5, 10)), np.zeros(5), np.zeros(58), np.zeros(6))
    with pytest.raises(ValueError, match="59 entries"):
        kitchen_sim_state_from_obs(np.zeros((3, 40)))


def test_every_store_shares_the_sqlite_base(tmp_path):
    for store_class in (TrajectoryLabelStore, PreferenceStore, StateQueryStore):
        assert issubclass(store_class, SQLiteStore)
        store = store_class(tmp_path / store_class.__name__ / "feedback.db")
        with store._connect() as db:
            assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_state_queries_keep_their_first_answer_and_count_with_the_preferences(tmp_path):
    episode = Episode(
        id="e0",
        boundary_obs=np.arange(3 * 4, dtype=np.float32).reshape(3, 4),
        skills=np.zeros((2, 2), dtype=np.float32),
        true_rewards=np.zeros(2),
        stages=np.array([0, 0, 1]),
        qpos=np.zeros((3, 5)),
        qvel=np.zeros((3, 5)),
    )
    query = StateQuery.from_episode(episode, 2)
    assert (query.key, query.true_stage, query.qpos.shape) == ("e0#2", 1, (5,))
    store = StateQueryStore(tmp_path / "preferences.db")
    first = store.record_state("run", "task", query, 1, "scripted")
    assert store.record_state("run", "task", query, 0, "scripted") == first  # asked before: kept
    store.record_state("run", "task", StateQuery.from_episode(episode, 1), None, "scripted")
    store.post("run", "task", seg("a@0"), seg("b@0", seed=1))
    assert store.counts("run") == {"open": 1, "answered": 1, "skipped": 1}
    answers = store.state_answers("run")
    assert [(a["key"], a["stage"], a["meta"]["true_stage"]) for a in answers] == [("e0#2", 1, 1), ("e0#1", None, 0)]
    np.testing.assert_array_equal(answers[0]["obs"], episode.boundary_obs[2])
