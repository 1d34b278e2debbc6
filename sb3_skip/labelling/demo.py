"""Demo queries, to try the labelling app without a trainer (and to make the README's screenshot).

``python -m sb3_skip.labelling.demo --store demo.db``, then ``sb3-skip label --store demo.db``;
``--screenshot app.png`` also serves the app, waits for the clips and saves a screenshot of the first
query taken by headless Chromium (Playwright and ``/usr/bin/chromium``, as in the tests).

It records one scripted demonstration (microwave, then kettle) and one episode of uniform random
actions from the kitchen's start state, cuts them into segments of 50 env steps (what a query of
M = 5 skills shows), and posts preference queries that pair them under the task
``KitchenMicrowaveKettle-v0``, plus trajectory requests for both episodes. The segments are not skill
env segments (their skills are zeros): they serve to look at, not to train a reward model.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

#: Env steps per demo segment (M = 5 skills of H = 10 steps).
SEGMENT_STEPS = 50
DEMO_TASK = "KitchenMicrowaveKettle-v0"


def _segment(name: str, observations: np.ndarray, start: int):
    from sb3_skip.feedback.segment import Segment

    states = observations[start : start + SEGMENT_STEPS + 1]
    boundary = states[::10]
    return Segment(
        key=f"{name}@{start}",
        episode=name,
        start=start,
        obs=boundary[:-1],
        skills=np.zeros((len(boundary) - 1, 10)),
        true_rewards=np.zeros(len(boundary) - 1),
        last_obs=boundary[-1],
        stages=np.zeros(len(boundary), int),
        states=states,
    )


def demo_episodes(seed: int = 0):
    """A scripted demonstration (microwave, kettle) and a random-action episode, as EpisodeRecords."""
    from sb3_skip.envs.kitchen import KitchenTaskEnv
    from sb3_skip.envs.recording import EpisodeRecorder
    from sb3_skip.experts import rollout_expert

    env = KitchenTaskEnv(("microwave", "kettle"))
    expert = rollout_expert(env, ["microwave", "kettle"], seed=seed, action_noise=0.05)
    obs, _ = env.reset(seed=seed + 1)
    recorder = EpisodeRecorder(obs, env.unwrapped.data)
    rng = np.random.default_rng(seed)
    for _ in range(120):
        action = rng.uniform(-1, 1, 9)
        obs, *_ = env.step(action)
        recorder.add(action, obs)
    env.close()
    return expert, recorder.record("random", seed + 1)


def post_demo(store_path: str | os.PathLike, seed: int = 0) -> tuple[list[int], list[int]]:
    """Post the demo queries and trajectory requests; returns their ids."""
    from sb3_skip.feedback.labels import TrajectoryLabelStore
    from sb3_skip.feedback.preference_store import PreferenceStore

    expert, random = demo_episodes(seed)
    demo = [_segment("demo-expert", expert.observations, start) for start in range(0, len(expert) - SEGMENT_STEPS, SEGMENT_STEPS)]
    noise = [_segment("demo-random", random.observations, start) for start in (0, 60)]
    store = PreferenceStore(store_path)
    pairs = [(demo[0], noise[0]), (noise[1], demo[1]), (demo[0], demo[2 % len(demo)]), (noise[0], noise[1])]
    ids = [store.post("demo", DEMO_TASK, a, b, priority=len(pairs) - i) for i, (a, b) in enumerate(pairs)]
    store.set_run("demo", DEMO_TASK, label_budget=len(pairs))
    requests = TrajectoryLabelStore(store_path).request_many(
        [("demo:expert", expert.qpos, expert.qvel), ("demo:random", random.qpos, random.qvel)], dataset="demo"
    )
    return ids, requests


def screenshot(
    store_path: str | os.PathLike, out: str | os.PathLike, port: int = 8765, chromium: str = "/usr/bin/chromium"
) -> Path:
    """Serve the store with ``sb3-skip label``, wait until every clip is rendered, screenshot the first query."""
    import signal
    import subprocess
    import time

    import httpx
    from playwright.sync_api import sync_playwright

    server = subprocess.Popen(
        [sys.executable, "-m", "sb3_skip.cli.main", "label", "--store", str(store_path), "--port", str(port)],
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 600
        while True:
            try:
                status = httpx.get(f"http://127.0.0.1:{port}/api/status", timeout=5).json()
                if not status["preferences"]["rendering"] and not status["trajectories"]["rendering"]:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError("the clips were not rendered in 10 minutes")
            time.sleep(1)
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, headless=True, args=["--no-sandbox"])
            # bypass_csp: Playwright's waiting predicates use eval, which the app's policy forbids.
            page = browser.new_context(viewport={"width": 960, "height": 770}, bypass_csp=True).new_page()
            page.goto(f"http://127.0.0.1:{port}/")
            page.fill("#annotator", "alice")
            page.press("#annotator", "Enter")
            page.wait_for_function("document.body.dataset.item !== ''")
            time.sleep(2.2)  # into the clips
            page.screenshot(path=str(out))
            browser.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(30)
    return Path(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Post demo queries to a store, to try `sb3-skip label`.")
    parser.add_argument("--store", required=True, help="the SQLite store to post to")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--screenshot", default=None, metavar="PNG", help="also serve the app and save a screenshot here")
    parser.add_argument("--port", type=int, default=8765, help="the port --screenshot serves on")
    args = parser.parse_args(argv)
    ids, requests = post_demo(Path(args.store), args.seed)
    print(
        f"posted {len(ids)} preference queries and {len(requests)} trajectory requests to {args.store}; "
        f"now run: sb3-skip label --store {args.store}"
    )
    if args.screenshot:
        print(f"wrote {screenshot(args.store, args.screenshot, args.port)}")
    return 0


if __name__ == "__main__":
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.execve(
            sys.executable, [sys.executable, "-m", "sb3_skip.labelling.demo", *sys.argv[1:]], {**os.environ, "MUJOCO_GL": "egl"}
        )
    sys.exit(main())
