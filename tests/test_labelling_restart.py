"""Nothing is lost: the app killed with SIGKILL mid-session keeps every answer; trajectory labels reach extraction."""

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from sb3_skip.data.dataset import load_offline_dataset, write_dataset
from sb3_skip.envs.episode import EpisodeRecord
from sb3_skip.feedback.labels import TrajectoryLabelStore
from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.feedback.segment import Segment
from sb3_skip.feedback.trajectory_teacher import SourceTeacher
from sb3_skip.labelling.app import create_app
from sb3_skip.labelling.auth import TOKEN_HEADER
from sb3_skip.labelling.clips import ClipSettings
from sb3_skip.labelling.requests import choose_trajectories
from sb3_skip.labelling.worker import ClipWorker

TOKEN = "restart-test-token-0123456789"
AUTH = {TOKEN_HEADER: TOKEN}

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")  # Minari's "no author / permalink" notes


def segment(key: str, seed: int) -> Segment:
    rng = np.random.default_rng(seed)
    obs = 0.05 * rng.normal(size=(2, 59))
    return Segment(
        key=key,
        episode=key.split("@")[0],
        start=0,
        obs=obs[:-1],
        skills=np.zeros((1, 10)),
        true_rewards=np.zeros(1),
        last_obs=obs[-1],
        stages=np.zeros(2, int),
    )


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry))
    return out


def _gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except OSError:
        return True


def _start_app(store: Path, port: int) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sb3_skip.cli.main",
            "label",
            "--store",
            str(store),
            "--port",
            str(port),
            "--token",
            TOKEN,
            "--clip-size",
            "32",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise AssertionError(f"the app exited: {process.stdout.read()}")
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/status", timeout=2).status_code == 200:
                return process
        except httpx.HTTPError:
            time.sleep(0.2)
    raise AssertionError("the app did not start")


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)  # its own session: the app and its worker only
    process.wait(10)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_every_answer_given_before_a_sigkill_is_there_after_the_restart(tmp_path):
    store_path = tmp_path / "labels.db"
    store = PreferenceStore(store_path)
    for i in range(8):
        store.post("run", "KitchenMicrowave-v0", segment(f"a{i}@0", i), segment(f"b{i}@0", 20 + i), priority=8 - i)
    port = _free_port()
    app = _start_app(store_path, port)
    acknowledged: list[tuple[int, str]] = []
    try:
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 120
        while len(httpx.get(f"{url}/api/preferences/next", params={"limit": 10}).json()["items"]) < 8:
            assert time.monotonic() < deadline, "the worker did not render the clips"
            time.sleep(0.2)
        helpers = _children(app.pid)  # the clip worker process (and multiprocessing's resource tracker)
        assert any("spawn_main" in Path(f"/proc/{pid}/cmdline").read_text() for pid in helpers)

        # An annotator answers as fast as it can; the app is killed after the fourth acknowledgement.
        fourth = threading.Event()

        def annotate():
            with httpx.Client(base_url=url, timeout=5) as client:
                for i, query_id in enumerate(range(1, 9)):
                    answer = ("left", "right", "equal", "cant_tell")[i % 4]
                    try:
                        response = client.post(
                            f"/api/preferences/{query_id}/answer",
                            headers=AUTH,
                            json={"answer": answer, "annotator": f"annotator-{i % 2}"},
                        )
                    except httpx.HTTPError:
                        return  # the app is gone
                    if response.status_code == 200:
                        acknowledged.append((query_id, answer))
                        if len(acknowledged) == 4:
                            fourth.set()

        thread = threading.Thread(target=annotate)
        thread.start()
        assert fourth.wait(60)
        os.kill(app.pid, signal.SIGKILL)
        app.wait(10)
        thread.join(30)
        # The worker notices that its server is gone and exits by itself.
        deadline = time.monotonic() + 30
        while not all(_gone(pid) for pid in helpers):
            assert time.monotonic() < deadline, "the clip worker outlived the killed app"
            time.sleep(0.1)
    finally:
        _stop(app)

    assert len(acknowledged) >= 4
    labels = {"left": 0.0, "right": 1.0, "equal": 0.5, "cant_tell": None}
    for query_id, answer in acknowledged:  # every acknowledged answer survived the kill
        stored = store.get_answer(query_id)
        assert stored is not None and stored.label == labels[answer], (query_id, answer)
        assert stored.annotator == f"annotator-{(query_id - 1) % 2}"
    answered = {q for q, _ in acknowledged}

    # Restarted: nothing answered is asked again, and a second answer is refused.
    app = _start_app(store_path, port)
    try:
        listed = {
            item["id"]
            for item in httpx.get(f"http://127.0.0.1:{port}/api/preferences/next", params={"limit": 10}).json()["items"]
        }
        stored_ids = {q for q in range(1, 9) if store.get_answer(q) is not None}
        assert answered <= stored_ids and listed == set(range(1, 9)) - stored_ids
        first = min(answered)
        again = httpx.post(
            f"http://127.0.0.1:{port}/api/preferences/{first}/answer", headers=AUTH, json={"answer": "left", "annotator": "late"}
        )
        assert again.status_code == 409
    finally:
        _stop(app)


def _record(rng, steps, source, seed):
    qpos = 0.05 * rng.normal(size=(steps + 1, 30))
    return EpisodeRecord(
        observations=rng.normal(size=(steps + 1, 59)),
        actions=rng.uniform(-1, 1, (steps, 9)),
        rewards=np.zeros(steps),
        qpos=qpos,
        qvel=np.zeros((steps + 1, 29)),
        source=source,
        seed=seed,
    )


@pytest.fixture(autouse=True)
def minari_root(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path_factory.mktemp("minari-root")))


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_trajectory_labels_given_in_the_app_are_what_extraction_reads(tmp_path, capsys):
    from sb3_skip.cli.main import main
    from sb3_skip.skills.config import ExtractionConfig
    from sb3_skip.skills.extraction import SkillExtractor

    rng = np.random.default_rng(0)
    records = [_record(rng, 12, source, seed) for seed, source in enumerate(("expert", "random", "expert", "random"))]
    dataset_dir = write_dataset(records, tmp_path / "toy-v0")
    dataset = load_offline_dataset(dataset_dir)
    store_path = tmp_path / "labels.db"
    # The same draw as the simulated teacher's for the same fraction and seed.
    expected = SourceTeacher().label_fraction(dataset, TrajectoryLabelStore(tmp_path / "sim.db"), 0.5, seed=3)
    assert sorted(choose_trajectories(dataset, TrajectoryLabelStore(store_path), 0.5, seed=3)) == sorted(expected)
    assert (
        main(
            [
                "label",
                "--store",
                str(store_path),
                "--request-trajectories",
                str(dataset_dir),
                "--label-fraction",
                "0.5",
                "--seed",
                "3",
            ]
        )
        == 0
    )
    assert "requested 2 new trajectory labels" in capsys.readouterr().out
    assert (
        main(
            [
                "label",
                "--store",
                str(store_path),
                "--request-trajectories",
                str(dataset_dir),
                "--label-fraction",
                "0.5",
                "--seed",
                "3",
            ]
        )
        == 0
    )  # a rerun asks for nothing more
    assert "requested 0 new" in capsys.readouterr().out
    store = TrajectoryLabelStore(store_path)
    assert store.request_counts() == {"requested": 2, "labelled": 0, "open": 2}
    np.testing.assert_allclose(store.get_request(1).qpos, dataset.get(store.open_requests()[0].episode_id).qpos)

    # Nothing is labelled yet: extraction with --teacher store says so.
    config = ExtractionConfig(
        dataset=str(dataset_dir), out=str(tmp_path / "skills.pt"), teacher="store", labels=str(store_path), progress=False
    )
    with pytest.raises(ValueError, match="No labels for this dataset"):
        SkillExtractor(config)._labels()

    settings = ClipSettings(width=32, height=32, trajectory_stride=4)
    worker = ClipWorker(store_path, tmp_path / "clips", settings)
    assert worker.render_pending() == 2 and worker.frames_rendered == 2 * 4  # states 0, 4, 8, 12
    worker.close()
    client = TestClient(create_app(store_path, tmp_path / "clips", settings, token=TOKEN), base_url="http://127.0.0.1")
    given = {}
    for item in client.get("/api/trajectories/next", params={"limit": 5}).json()["items"]:
        label = "structured" if dataset.get(item["episode_id"]).source == "expert" else "noisy"
        response = client.post(
            f"/api/trajectories/{item['id']}/answer", json={"label": label, "annotator": "frank"}, headers=AUTH
        )
        assert response.status_code == 200
        given[item["episode_id"]] = label
    assert len(given) == 2 and store.labels() == given

    labels = SkillExtractor(config)._labels()  # what `sb3-skip extract --teacher store --labels DB` trains on
    index = {episode_id: i for i, episode_id in enumerate(dataset.episode_ids)}
    assert labels == {index[e]: (1 if label == "structured" else 0) for e, label in given.items()}
