"""A real browser (Debian's chromium, headless, driven by Playwright) labels preference queries by keyboard."""

import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.feedback.segment import Segment
from sb3_skip.labelling.app import create_app
from sb3_skip.labelling.clips import ClipSettings
from sb3_skip.labelling.server import ServerThread
from sb3_skip.labelling.worker import ClipWorker

CHROMIUM = "/usr/bin/chromium"
TASK = "KitchenMicrowaveKettle-v0"
#: Small clips of 7 frames (0.58 s at 12 fps), so they loop several times during the test.
SETTINGS = ClipSettings(width=64, height=64, fps=12)


def segment(key: str, seed: int) -> Segment:
    """A segment whose 7 atomic states swing the arm (clearly moving clips)."""
    rng = np.random.default_rng(seed)
    states = np.zeros((7, 59))
    states[:, :7] = np.linspace(0, 1, 7)[:, None] * rng.uniform(-1, 1, 7)
    obs = states[[0, 3, 6]]
    return Segment(
        key=key,
        episode=key.split("@")[0],
        start=0,
        obs=obs[:-1],
        skills=np.zeros((2, 10)),
        true_rewards=np.zeros(2),
        last_obs=obs[-1],
        stages=np.zeros(3, int),
        states=states,
    )


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_a_browser_sees_two_playing_clips_and_answers_by_keyboard(tmp_path):
    if not Path(CHROMIUM).is_file():
        pytest.skip(f"{CHROMIUM} is missing (Debian's chromium package; .ci/run installs it)")
    from playwright.sync_api import sync_playwright

    path = tmp_path / "labels.db"
    store = PreferenceStore(path)
    first = store.post("run", TASK, segment("a@0", 1), segment("b@0", 2), priority=0.9)
    second = store.post("run", TASK, segment("c@0", 3), segment("d@0", 4), priority=0.4)
    store.set_run("run", TASK, label_budget=10)
    worker = ClipWorker(path, tmp_path / "clips", SETTINGS)
    assert worker.render_pending() == 2
    worker.close()
    app = create_app(path, tmp_path / "clips", SETTINGS, loopback=True)

    with ServerThread(app) as server, sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=CHROMIUM, headless=True, args=["--no-sandbox", "--autoplay-policy=no-user-gesture-required"]
        )
        try:
            # The app's Content-Security-Policy forbids eval; Playwright's waiting predicates need it.
            page = browser.new_context(viewport={"width": 1100, "height": 760}, bypass_csp=True).new_page()
            errors = []
            page.on("pageerror", lambda error: errors.append(str(error)))
            page.goto(server.url)
            assert page.evaluate("document.createElement('video').canPlayType('video/mp4; codecs=\"avc1.42E01E\"')")
            page.fill("#annotator", "browser tester")
            page.press("#annotator", "Enter")
            page.wait_for_function(f"document.body.dataset.item === '{first}'", timeout=30_000)

            # Two clips playing: loaded, not paused, their clocks moving, and in sync.
            playing = """() => { const v = [document.getElementById('clip-left'), document.getElementById('clip-right')];
                return v.every(x => x.readyState >= 2 && !x.paused && x.videoWidth === 64) &&
                       v.every(x => x.currentTime > 0.05); }"""
            page.wait_for_function(playing, timeout=30_000)
            clocks = []
            for _ in range(4):
                clocks.append(
                    page.evaluate(
                        "[document.getElementById('clip-left').currentTime, document.getElementById('clip-right').currentTime]"
                    )
                )
                time.sleep(0.15)
            assert len({round(c[0], 3) for c in clocks}) > 1, clocks  # time moves (it loops, so not monotonically)
            assert all(abs(left - right) < 0.3 for left, right in clocks), clocks
            assert "answered 0 / asked 2 / budget 10" in page.text_content("#progress")
            assert "microwave" in page.text_content("#instructions")
            page.select_option("#speed", "2")
            assert page.evaluate("[...document.querySelectorAll('#preference-view video')].map(v => v.playbackRate)") == [2, 2]
            page.screenshot(path=str(tmp_path / "labelling.png"))
            assert (tmp_path / "labelling.png").stat().st_size > 10_000
            if os.environ.get("SB3_SKIP_LABELLING_SCREENSHOT"):
                shutil.copy(tmp_path / "labelling.png", os.environ["SB3_SKIP_LABELLING_SCREENSHOT"])

            # Keyboard answers: left arrow = segment 0 preferred; then E = equal for the next query.
            page.keyboard.press("ArrowLeft")
            page.wait_for_function(f"document.body.dataset.item === '{second}'", timeout=30_000)
            answer = store.get_answer(first)
            assert answer is not None and answer.label == 0.0 and answer.annotator == "browser tester"
            assert f"Saved left for query {first}" in page.text_content("#message")
            page.keyboard.press("e")
            page.wait_for_function("document.getElementById('message').textContent.includes('Saved equal')", timeout=30_000)
            assert store.get_answer(second).label == 0.5 and store.get_answer(second).annotator == "browser tester"
            page.wait_for_function("document.getElementById('message').textContent.includes('Nothing to label')", timeout=30_000)
            assert store.counts() == {"open": 0, "answered": 2, "skipped": 0}
            assert not errors, errors
        finally:
            browser.close()
