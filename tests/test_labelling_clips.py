"""Clips: ids, fast headless rendering from stored simulator states, the cache, the background worker."""

import os
import time

import numpy as np
import pytest

from sb3_skip.feedback.labels import TrajectoryLabelStore
from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.feedback.segment import Segment
from sb3_skip.labelling.clips import (
    ClipCache,
    ClipId,
    ClipSettings,
    KitchenClipRenderer,
    parse_clip_id,
    preference_identity,
    segment_qpos,
    subsample,
)
from sb3_skip.labelling.worker import ClipWorker, start_worker_process
from sb3_skip.preferences.segments import kitchen_sim_state_from_obs

SETTINGS = ClipSettings(width=32, height=24, fps=12)


def segment(key, seed=0, obs_dim=59, states=False):
    rng = np.random.default_rng(seed)
    extra = {}
    if states:
        extra = {"states": 0.05 * rng.normal(size=(5, 59)), "qpos": 0.05 * rng.normal(size=(3, 30)), "qvel": np.zeros((3, 29))}
    return Segment(
        key=key,
        episode="e",
        start=0,
        obs=0.05 * rng.normal(size=(2, obs_dim)),
        skills=np.zeros((2, 10)),
        true_rewards=np.zeros(2),
        last_obs=0.05 * rng.normal(size=obs_dim),
        stages=np.zeros(3, int),
        **extra,
    )


def test_clip_ids_are_the_only_names_accepted():
    assert parse_clip_id("pref-12-left") == ClipId("pref", 12, "left")
    assert parse_clip_id("pref-3-right") == ClipId("pref", 3, "right")
    assert parse_clip_id("traj-7") == ClipId("traj", 7)
    assert str(ClipId("pref", 12, "left")) == "pref-12-left"
    for bad in (
        "pref-0-left",
        "pref-01-left",
        "pref-1-up",
        "traj-",
        "traj-1.mp4",
        "../traj-1",
        "traj-1/..",
        "TRAJ-1",
        "pref-1-left\n",
        " traj-1",
        "traj-" + "9" * 30,
        "",
        None,
    ):
        with pytest.raises(ValueError, match="clip id is"):
            parse_clip_id(bad)


def test_clip_settings_are_validated():
    with pytest.raises(ValueError, match="even number"):
        ClipSettings(width=33)
    with pytest.raises(ValueError, match="fps"):
        ClipSettings(fps=0)
    assert ClipSettings().width == 256 and ClipSettings().height == 256


@pytest.mark.slow
def test_the_renderer_uses_fast_settings_and_poses_the_kitchen_from_qpos():
    import mujoco

    renderer = KitchenClipRenderer(32, 24)
    try:
        assert renderer.model.vis.quality.offsamples == 0
        assert renderer.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] == 0
        assert renderer.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] == 0
        qpos = np.zeros((2, 30))
        qpos[1, :7] = [1.0, -1.0, 1.0, -2.0, 0.5, 1.0, 1.5]  # the arm moves between the frames
        frames = renderer.frames(qpos)
        assert len(frames) == 2 and frames[0].shape == (24, 32, 3) and frames[0].dtype == np.uint8
        assert np.abs(frames[0].astype(int) - frames[1].astype(int)).sum() > 0
        with pytest.raises(ValueError, match="qpos of shape"):
            renderer.frames(np.zeros((3, 29)))
        with pytest.raises(ValueError, match="NaN"):
            renderer.frames(np.full((1, 30), np.nan))
    finally:
        renderer.close()


def test_segments_render_from_atomic_states_first_then_boundary_states():
    full = segment("a@0", states=True)
    np.testing.assert_array_equal(segment_qpos(full), kitchen_sim_state_from_obs(full.states)[0])  # every env step
    without_states = segment("a@0", states=True)
    without_states.states = None
    np.testing.assert_array_equal(segment_qpos(without_states), without_states.qpos)  # skill boundaries
    plain = segment("b@0")
    assert segment_qpos(plain).shape == (3, 30)  # from the 59-dim boundary observations
    with pytest.raises(ValueError, match="no kitchen states"):
        segment_qpos(segment("c@0", obs_dim=12))
    assert subsample(np.arange(10)[:, None], 3, 100)[:, 0].tolist() == [0, 3, 6, 9]
    assert subsample(np.arange(11)[:, None], 3, 100)[:, 0].tolist() == [0, 3, 6, 9, 10]
    assert len(subsample(np.arange(1000)[:, None], 1, 50)) == 50


@pytest.mark.slow
def test_the_worker_renders_by_priority_records_failures_and_names_files_by_content(tmp_path):
    path = tmp_path / "labels.db"
    store = PreferenceStore(path)
    low = store.post("r", "t", segment("a@0", 1), segment("b@0", 2), priority=0.1)
    high = store.post("r", "t", segment("c@0", 3, states=True), segment("d@0", 4), priority=0.8)
    broken = store.post("r", "t", segment("e@0", 5, obs_dim=12), segment("f@0", 6, obs_dim=12), priority=0.5)
    worker = ClipWorker(path, tmp_path / "clips", SETTINGS)
    cache = worker.cache
    ids = {q: store.get(q) for q in (low, high, broken)}

    def ready(query_id, side="left"):
        query = ids[query_id]
        return cache.ready(ClipId("pref", query_id, side), preference_identity("r", f"{query.seg0.key}|{query.seg1.key}", side))

    assert worker.render_next() and ready(high) and ready(high, "right") and not ready(low)  # the highest priority first
    worker.render_pending()
    assert ready(low) and ready(low, "right") and not ready(broken)
    query = ids[broken]
    reason = cache.failed(ClipId("pref", broken, "left"), preference_identity("r", f"{query.seg0.key}|{query.seg1.key}", "left"))
    assert "no kitchen states" in reason
    assert worker.render_pending() == 0  # failures are not retried forever
    assert worker.frames_rendered == 5 + 3 + 3 + 3  # states: every env step (5); boundaries: 3
    assert not [p for p in os.listdir(tmp_path / "clips") if "tmp" in p]  # written atomically
    # Another store reusing the ids (or other render settings) never sees these files.
    other = ClipCache(tmp_path / "clips", ClipSettings(width=32, height=24, fps=24))
    assert not other.ready(
        ClipId("pref", low, "left"), preference_identity("r", f"{ids[low].seg0.key}|{ids[low].seg1.key}", "left")
    )
    assert not cache.ready(
        ClipId("pref", low, "left"), preference_identity("r2", f"{ids[low].seg0.key}|{ids[low].seg1.key}", "left")
    )
    worker.close()


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_the_background_worker_process_renders_new_items_as_they_arrive(tmp_path):
    path = tmp_path / "labels.db"
    handle = start_worker_process(path, tmp_path / "clips", SETTINGS, poll_s=0.05)
    try:
        store = PreferenceStore(path)
        query_id = store.post("r", "t", segment("a@0", 1), segment("b@0", 2))
        labels = TrajectoryLabelStore(path)
        (request_id,) = labels.request_many([("toy-v0:0", 0.05 * np.ones((4, 30)), np.zeros((4, 29)))])
        cache = ClipCache(tmp_path / "clips", SETTINGS)
        from sb3_skip.labelling.clips import trajectory_identity

        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if cache.ready(ClipId("pref", query_id, "right"), preference_identity("r", "a@0|b@0", "right")) and cache.ready(
                ClipId("traj", request_id), trajectory_identity("toy-v0:0", "")
            ):
                break
            time.sleep(0.05)
        else:
            pytest.fail("the worker did not render the new query and request")
    finally:
        handle.stop()
    assert not handle.runner.is_alive() and handle.runner.exitcode == 0
