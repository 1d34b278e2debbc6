"""Benchmarks of the labelling app: clip rendering speed and answer latency.

``python -m sb3_skip.labelling.benchmark [--frames 150] [--answers 200] [--size 256] [--out FILE.json]``
(headless: ``MUJOCO_GL=egl``, which it sets itself when there is no display)

- **Rendering**: frames/s of :class:`~sb3_skip.labelling.clips.KitchenClipRenderer` at ``size`` x
  ``size`` with the fast settings (no multisampling, shadows or reflections) and, for comparison,
  with the model's own settings (its multisampling, shadows and reflections on; ``--default-frames``,
  as they are slow in software); then a whole clip
  (render + H.264 encode through :func:`~sb3_skip.labelling.clips.write_mp4`) in frames/s.
- **Answer latency**: ``sb3-skip label --no-render`` in its own process on loopback; a client posts
  ``answers`` answers one after another and times each from sending the POST to receiving the
  response, which the app sends only after the answer's SQLite transaction has committed
  (``synchronous=FULL``); each answer is then checked in the database from this process.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def arm_motion(frames: int, seed: int = 0) -> np.ndarray:
    """Joint positions of a smooth arm motion over the kitchen (the objects at rest), ``(frames, 30)``."""
    rng = np.random.default_rng(seed)
    start = np.array([0.15, -1.77, 1.84, -2.48, 0.26, 0.71, 1.6, 0.04, 0.04])
    qpos = np.zeros((frames, 30))
    phase = np.linspace(0, 2 * np.pi, frames)[:, None]
    qpos[:, :9] = start + 0.4 * np.sin(phase + rng.uniform(0, np.pi, 9)) * rng.uniform(0.3, 1.0, 9)
    return qpos


def bench_render(frames: int, size: int, default_frames: int = 10) -> dict[str, float]:
    import mujoco

    from sb3_skip.labelling.clips import KitchenClipRenderer, kitchen_camera, kitchen_model_path, write_mp4

    qpos = arm_motion(frames)
    out: dict[str, float] = {}
    renderer = KitchenClipRenderer(size, size)
    renderer.frames(qpos[:3])  # warm-up (context, textures)
    start = time.perf_counter()
    images = renderer.frames(qpos)
    out["fast_render_fps"] = frames / (time.perf_counter() - start)
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        images = renderer.frames(qpos)
        write_mp4(images, Path(folder) / "clip.mp4", fps=12)
        out["fast_clip_fps"] = frames / (time.perf_counter() - start)
        out["clip_bytes_per_frame"] = (Path(folder) / "clip.mp4").stat().st_size / frames
    renderer.close()

    # The same scene with the model's own quality settings, for comparison.
    model = mujoco.MjModel.from_xml_path(str(kitchen_model_path()))
    out["default_offsamples"] = int(model.vis.quality.offsamples)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), size)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), size)
    data = mujoco.MjData(model)
    slow = mujoco.Renderer(model, height=size, width=size)
    slow.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 1
    slow.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 1
    camera = kitchen_camera()
    for row in qpos[:3]:
        data.qpos[:] = row
        mujoco.mj_forward(model, data)
        slow.update_scene(data, camera=camera)
        slow.render()
    start = time.perf_counter()
    for row in qpos[:default_frames]:
        data.qpos[:] = row
        mujoco.mj_forward(model, data)
        slow.update_scene(data, camera=camera)
        slow.render()
    out["default_render_fps"] = default_frames / (time.perf_counter() - start)
    slow.close()
    return out


def _segment(key: str, seed: int):
    from sb3_skip.feedback.segment import Segment

    rng = np.random.default_rng(seed)
    obs = 0.05 * rng.normal(size=(6, 59))
    return Segment(
        key=key,
        episode=key.split("@")[0],
        start=0,
        obs=obs[:-1],
        skills=np.zeros((5, 10)),
        true_rewards=np.zeros(5),
        last_obs=obs[-1],
        stages=np.zeros(6, int),
    )


def bench_answers(answers: int) -> dict[str, float]:
    import httpx

    from sb3_skip.feedback.preference_store import PreferenceStore

    token = "benchmark-token-0123456789"
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "labels.db"
        store = PreferenceStore(path)
        ids = [
            store.post("bench", "KitchenMicrowave-v0", _segment(f"a{i}@0", i), _segment(f"b{i}@0", i + 1)) for i in range(answers)
        ]
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        server = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "sb3_skip.cli.main",
                "label",
                "--store",
                str(path),
                "--port",
                str(port),
                "--token",
                token,
                "--no-render",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        try:
            url = f"http://127.0.0.1:{port}"
            with httpx.Client(base_url=url, timeout=10) as client:
                deadline = time.monotonic() + 120
                while True:
                    try:
                        if client.get("/api/status").status_code == 200:
                            break
                    except httpx.HTTPError:
                        pass
                    if time.monotonic() > deadline:
                        raise RuntimeError("the app did not start")
                    time.sleep(0.2)
                latencies, server_ms = [], []
                for i, query_id in enumerate(ids):
                    body = {"answer": ("left", "right", "equal", "cant_tell")[i % 4], "annotator": "benchmark"}
                    start = time.perf_counter()
                    response = client.post(f"/api/preferences/{query_id}/answer", json=body, headers={"X-Label-Token": token})
                    latencies.append(1000 * (time.perf_counter() - start))
                    if response.status_code != 200:
                        raise RuntimeError(response.text)
                    server_ms.append(response.json()["store_ms"])
                    if store.get_answer(query_id) is None:
                        raise RuntimeError(f"answer {query_id} acknowledged but not in the database")
        finally:
            os.killpg(server.pid, signal.SIGTERM)
            server.wait(20)
    values = np.asarray(latencies)
    return {
        "answers": answers,
        "latency_ms_median": float(np.median(values)),
        "latency_ms_p95": float(np.percentile(values, 95)),
        "latency_ms_max": float(values.max()),
        "server_store_ms_median": float(np.median(server_ms)),
    }


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=150, help="frames rendered per setting")
    parser.add_argument("--default-frames", type=int, default=10, help="frames rendered with the slow default settings")
    parser.add_argument("--size", type=int, default=256, help="frame width and height")
    parser.add_argument("--answers", type=int, default=200, help="answers posted")
    parser.add_argument("--out", default=None, help="also write the results here (JSON)")
    args = parser.parse_args(argv)
    results: dict[str, float | str] = {
        "size": args.size,
        "frames": args.frames,
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count() or 0,
    }
    results.update(bench_render(args.frames, args.size, min(args.default_frames, args.frames)))
    results.update(bench_answers(args.answers))
    for key, value in results.items():
        print(f"{key}: {value:.2f}" if isinstance(value, float) else f"{key}: {value}")
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1) + "\n")
    return results


if __name__ == "__main__":
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        # importing sb3_skip already chose MuJoCo's OpenGL backend: start again headless
        os.execve(
            sys.executable,
            [sys.executable, "-m", "sb3_skip.labelling.benchmark", *sys.argv[1:]],
            {**os.environ, "MUJOCO_GL": "egl"},
        )
    main()
