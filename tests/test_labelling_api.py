"""The labelling app's HTTP API, in process: priorities, attributed answers, validation, tokens, traversal, export."""

import csv
import io
import json

import numpy as np
import pytest
from fastapi.testclient import TestClient

from sb3_skip.feedback.labels import TrajectoryLabelStore
from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.feedback.segment import Segment
from sb3_skip.labelling.app import create_app
from sb3_skip.labelling.auth import TOKEN_COOKIE, TOKEN_HEADER, is_loopback
from sb3_skip.labelling.clips import ClipSettings
from sb3_skip.labelling.export import export_labels
from sb3_skip.labelling.worker import ClipWorker

TOKEN = "test-token-0123456789abcdef"
AUTH = {TOKEN_HEADER: TOKEN}
TASK = "KitchenMicrowave-v0"
#: Tiny clips: 3 frames of 32 x 32 per segment.
SETTINGS = ClipSettings(width=32, height=32, fps=12, trajectory_stride=1)


def segment(key: str, seed: int, m: int = 2) -> Segment:
    """A short kitchen segment without atomic states: rendered from its m + 1 boundary observations."""
    rng = np.random.default_rng(seed)
    obs = 0.05 * rng.normal(size=(m + 1, 59))
    return Segment(
        key=key,
        episode=key.split("@")[0],
        start=0,
        obs=obs[:-1],
        skills=rng.uniform(-1, 1, (m, 10)),
        true_rewards=np.zeros(m),
        last_obs=obs[-1],
        stages=np.zeros(m + 1, int),
    )


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A store with three open queries (priorities 0.2, 0.9, 0.5) and two trajectory requests, all rendered."""
    folder = tmp_path_factory.mktemp("labelling-api")
    path = folder / "labels.db"
    store = PreferenceStore(path)
    for i, priority in enumerate((0.2, 0.9, 0.5)):
        store.post("run-a", TASK, segment(f"a{i}@0", i), segment(f"b{i}@0", 10 + i), priority=priority)
    store.set_run("run-a", TASK, label_budget=40)
    labels = TrajectoryLabelStore(path)
    rng = np.random.default_rng(5)
    labels.request_many(
        [(f"toy-v0:{i}", 0.05 * rng.normal(size=(3, 30)), np.zeros((3, 29))) for i in range(2)], dataset="data/toy-v0"
    )
    worker = ClipWorker(path, folder / "clips", SETTINGS)
    assert worker.render_pending() == 5  # 3 queries (both clips each) + 2 trajectories
    worker.close()
    return folder


@pytest.fixture
def env(rendered, tmp_path):
    """A fresh copy of the rendered store per test, and a loopback client (Host 127.0.0.1)."""
    import shutil

    shutil.copytree(rendered, tmp_path / "copy")
    path = tmp_path / "copy" / "labels.db"
    app = create_app(path, tmp_path / "copy" / "clips", SETTINGS, token=TOKEN, loopback=True)
    client = TestClient(app, base_url="http://127.0.0.1:8000")
    return client, path


@pytest.mark.slow
def test_open_queries_are_listed_by_priority_only_once_their_clips_exist(env):
    client, path = env
    response = client.get("/api/preferences/next", params={"limit": 10})
    assert response.status_code == 200
    items = response.json()["items"]
    assert [item["id"] for item in items] == [2, 3, 1]  # priorities 0.9, 0.5, 0.2
    assert [item["priority"] for item in items] == [0.9, 0.5, 0.2]
    first = items[0]
    assert first["task"] == TASK and "microwave" in first["instructions"]
    assert first["progress"] == {"task": TASK, "runs": 1, "open": 3, "answered": 0, "skipped": 0, "asked": 3, "label_budget": 40}
    assert "true_returns" not in json.dumps(items)  # the simulator's truth never reaches the annotator
    # A new query with the highest priority is not shown before its clips are rendered.
    PreferenceStore(path).post("run-a", TASK, segment("c@0", 30), segment("d@0", 31), priority=5.0)
    data = client.get("/api/preferences/next", params={"limit": 10}).json()
    assert [item["id"] for item in data["items"]] == [2, 3, 1] and data["rendering"] == 1
    assert client.get("/api/status").json()["preferences"]["rendering"] == 1
    # The clips are served by id, as H.264 MP4.
    clip = client.get(first["clips"]["left"])
    assert clip.status_code == 200 and clip.headers["content-type"] == "video/mp4"
    assert clip.content[4:8] == b"ftyp" and b"avc1" in clip.content
    assert client.get("/api/clips/pref-4-left").status_code == 404  # not rendered yet
    assert "not rendered yet" in client.get("/api/clips/pref-4-left").json()["detail"]


def test_answers_are_stored_with_their_annotator_and_never_asked_again(env):
    client, path = env
    store = PreferenceStore(path)
    for query_id, answer, name in ((2, "left", "alice"), (3, "right", "bob"), (1, "equal", "alice")):
        response = client.post(f"/api/preferences/{query_id}/answer", json={"answer": answer, "annotator": name}, headers=AUTH)
        assert response.status_code == 200, response.text
        assert response.json()["stored"] is True
    assert store.get_answer(2).label == 0.0 and store.get_answer(2).annotator == "alice"  # left = segment 0
    assert store.get_answer(3).label == 1.0 and store.get_answer(3).annotator == "bob"  # right = segment 1
    assert store.get_answer(1).label == 0.5
    assert client.get("/api/preferences/next").json()["items"] == []
    again = client.post("/api/preferences/2/answer", json={"answer": "right", "annotator": "carol"}, headers=AUTH)
    assert again.status_code == 409 and "already answered" in again.json()["detail"]
    assert store.get_answer(2).label == 0.0 and store.get_answer(2).annotator == "alice"
    state = client.get("/api/preferences/2").json()
    assert state["status"] == "answered" and state["answer"]["answer"] == "left" and state["answer"]["annotator"] == "alice"
    progress = client.get("/api/status").json()["preferences"]["tasks"][0]
    assert (progress["answered"], progress["asked"], progress["label_budget"]) == (3, 3, 40)


def test_cant_tell_is_stored_as_a_skip(env):
    client, path = env
    assert (
        client.post("/api/preferences/1/answer", json={"answer": "cant_tell", "annotator": "dan"}, headers=AUTH).status_code
        == 200
    )
    query = PreferenceStore(path).get(1)
    assert query.status == "skipped" and query.label is None and query.annotator == "dan"
    assert [item["id"] for item in client.get("/api/preferences/next", params={"limit": 5}).json()["items"]] == [2, 3]


@pytest.mark.parametrize(
    "path, body, status, words",
    [
        ("/api/preferences/99/answer", {"answer": "left", "annotator": "a"}, 404, "No preference query with id 99"),
        ("/api/preferences/abc/answer", {"answer": "left", "annotator": "a"}, 422, "query_id"),
        ("/api/preferences/0/answer", {"answer": "left", "annotator": "a"}, 422, "greater than or equal to 1"),
        ("/api/preferences/-3/answer", {"answer": "left", "annotator": "a"}, 422, "query_id"),
        ("/api/preferences/99999999999999999999999/answer", {"answer": "left", "annotator": "a"}, 422, "query_id"),
        ("/api/preferences/2/answer", {"answer": "maybe", "annotator": "a"}, 422, "'left', 'right', 'equal' or 'cant_tell'"),
        ("/api/preferences/2/answer", {"answer": 1, "annotator": "a"}, 422, "answer"),
        ("/api/preferences/2/answer", {"answer": "left"}, 422, "annotator: Field required"),
        ("/api/preferences/2/answer", {"answer": "left", "annotator": ""}, 422, "annotator"),
        ("/api/preferences/2/answer", {"answer": "left", "annotator": "<script>"}, 422, "annotator name must be"),
        ("/api/preferences/2/answer", {"answer": "left", "annotator": "x" * 65}, 422, "annotator"),
        ("/api/preferences/2/answer", {"answer": "left", "annotator": "a", "label": 1}, 422, "label: Extra inputs"),
        ("/api/preferences/2/answer", None, 422, "Field required"),
        ("/api/trajectories/1/answer", {"label": "great", "annotator": "a"}, 422, "'structured' or 'noisy'"),
        ("/api/trajectories/77/answer", {"label": "noisy", "annotator": "a"}, 404, "No trajectory request with id 77"),
    ],
)
def test_invalid_ids_and_values_are_rejected_with_clear_errors(env, path, body, status, words):
    client, db = env
    response = client.post(path, json=body, headers=AUTH) if body is not None else client.post(path, headers=AUTH)
    assert response.status_code == status, response.text
    assert words in response.json()["detail"]
    assert PreferenceStore(db).counts() == {"open": 3, "answered": 0, "skipped": 0}
    assert len(TrajectoryLabelStore(db)) == 0


def test_bad_json_and_oversized_bodies_are_refused(env):
    client, _ = env
    response = client.post(
        "/api/preferences/2/answer", content=b"{not json", headers={**AUTH, "Content-Type": "application/json"}
    )
    assert response.status_code == 422 and "JSON" in response.json()["detail"]
    response = client.post("/api/preferences/2/answer", content=b"x" * 5000, headers={**AUTH, "Content-Type": "application/json"})
    assert response.status_code == 413


@pytest.mark.parametrize(
    "headers, status, words",
    [
        ({}, 401, "access token in the X-Label-Token header"),
        ({TOKEN_HEADER: "wrong-token-0123456789"}, 403, "Wrong access token"),
        ({TOKEN_HEADER: ""}, 403, "Wrong access token"),
    ],
)
def test_answers_without_the_right_token_are_refused(env, headers, status, words):
    client, db = env
    response = client.post("/api/preferences/2/answer", json={"answer": "left", "annotator": "a"}, headers=headers)
    assert response.status_code == status and words in response.json()["detail"]
    # The token in the URL or a cookie does not authorise a POST (another site could send the cookie).
    client.cookies.set(TOKEN_COOKIE, TOKEN, path="/api/")
    response = client.post(f"/api/preferences/2/answer?token={TOKEN}", json={"answer": "left", "annotator": "a"}, headers=headers)
    assert response.status_code in (401, 403)
    assert PreferenceStore(db).get_answer(2) is None


def test_loopback_pages_carry_the_token_and_other_hosts_are_refused(env):
    client, _ = env
    page = client.get("/")
    assert page.status_code == 200 and f'content="{TOKEN}"' in page.text
    assert client.get("/static/app.js").status_code == 200
    assert client.get("/api/status").status_code == 200  # reads need no token on loopback
    for host in ("evil.example", "127.0.0.1.evil.example", "10.0.0.5:8000"):
        response = client.get("/api/status", headers={"Host": host})
        assert response.status_code == 421 and "loopback" in response.json()["detail"]
    assert client.get("/", headers={"Host": "localhost:8000"}).status_code == 200
    assert client.get("/", headers={"Host": "[::1]:8000"}).status_code == 200
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost") and is_loopback("127.3.0.1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4") and not is_loopback("example.com")


def test_off_loopback_every_api_request_needs_the_token(rendered, tmp_path):
    app = create_app(rendered / "labels.db", rendered / "clips", SETTINGS, token=TOKEN, loopback=False)
    client = TestClient(app, base_url="http://192.168.1.20:8000")
    page = client.get("/")
    assert page.status_code == 200 and TOKEN not in page.text  # the page never carries it off loopback
    for url in ("/api/status", "/api/preferences/next", "/api/clips/pref-2-left", "/api/export", "/api/trajectories/next"):
        assert client.get(url).status_code == 401, url
        assert client.get(url, headers={TOKEN_HEADER: "nope-nope-nope-nope"}).status_code == 403, url
        assert client.get(url, params={"token": TOKEN}).status_code == 401, url  # not in URLs
    assert client.get("/api/status", headers=AUTH).status_code == 200
    # The session call sets an HttpOnly cookie that the video elements then send.
    session = client.post("/api/session", headers=AUTH)
    assert session.status_code == 200
    cookie = session.headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=strict" in cookie.replace("Strict", "strict")
    clip = client.get("/api/clips/pref-2-left")
    assert clip.status_code == 200 and clip.headers["content-type"] == "video/mp4"


TRAVERSALS = [
    "/api/clips/..%2F..%2Fsetup.py",
    "/api/clips/%2e%2e%2f%2e%2e%2fsetup.py",
    "/api/clips/pref-2-left%2F..%2F..%2Flabels.db",
    "/api/clips/pref-2-left.mp4",
    "/api/clips/pref-2-up",
    "/api/clips/pref-02-left",
    "/api/clips/traj-1%00",
    "/api/clips/%2Fetc%2Fpasswd",
    "/api/clips//etc/passwd",
    "/api/clips/..",
    "/api/clips/" + "9" * 80,
    "/static/..%2F..%2F..%2Fsetup.py",
    "/static/%2e%2e/app.py",
    "/static/index.html%00.js",
    "/static/../app.py",
    "/static/app.py",
    "/static/..",
    "/api/export?kind=../../labels.db",
    "/api/export?format=../../etc/passwd",
]


def test_path_traversal_attempts_are_refused(env):
    """Sent raw over HTTP (an HTTP client library would normalise the dots away before sending)."""
    import http.client

    from sb3_skip.labelling.server import ServerThread

    client, _ = env
    with ServerThread(client.app) as server:
        for url in TRAVERSALS:
            connection = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
            connection.putrequest("GET", url, skip_host=True, skip_accept_encoding=True)
            connection.putheader("Host", f"127.0.0.1:{server.port}")
            connection.endheaders()
            response = connection.getresponse()
            body = response.read()
            connection.close()
            assert response.status in (400, 404, 422), (url, response.status)
            assert b"SQLite format" not in body and b"root:" not in body, url
            assert b"def create_app" not in body and b"setup(" not in body and b"import " not in body, url
        # The same ids without the tricks are served.
        connection = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
        connection.request("GET", "/api/clips/pref-2-left")
        assert connection.getresponse().status == 200


def test_trajectory_requests_are_labelled_once(env):
    client, path = env
    items = client.get("/api/trajectories/next", params={"limit": 5}).json()["items"]
    assert [item["episode_id"] for item in items] == ["toy-v0:0", "toy-v0:1"]
    assert items[0]["steps"] == 2 and "Structured" in items[0]["instructions"]
    assert items[0]["progress"] == {"requested": 2, "labelled": 0, "open": 2}
    clip = client.get(items[0]["clip"])
    assert clip.status_code == 200 and clip.content[4:8] == b"ftyp"
    response = client.post(
        f"/api/trajectories/{items[0]['id']}/answer", json={"label": "structured", "annotator": "eve"}, headers=AUTH
    )
    assert response.status_code == 200 and response.json()["episode_id"] == "toy-v0:0"
    again = client.post(f"/api/trajectories/{items[0]['id']}/answer", json={"label": "noisy", "annotator": "eve"}, headers=AUTH)
    assert again.status_code == 409 and "labelled already" in again.json()["detail"]
    store = TrajectoryLabelStore(path)
    assert store.labels() == {"toy-v0:0": "structured"} and store.get("toy-v0:0")[1] == "eve"
    assert [item["episode_id"] for item in client.get("/api/trajectories/next", params={"limit": 5}).json()["items"]] == [
        "toy-v0:1"
    ]


def test_labels_export_to_csv_and_json(env, tmp_path):
    client, path = env
    client.post("/api/preferences/2/answer", json={"answer": "right", "annotator": "alice"}, headers=AUTH)
    client.post("/api/preferences/3/answer", json={"answer": "cant_tell", "annotator": "bob"}, headers=AUTH)
    client.post("/api/trajectories/2/answer", json={"label": "noisy", "annotator": "eve"}, headers=AUTH)
    response = client.get("/api/export", params={"kind": "preferences", "format": "csv"})
    assert response.status_code == 200 and response.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(response.text)))
    assert [(r["query_id"], r["answer"], r["label"], r["annotator"], r["segment0"]) for r in rows] == [
        ("2", "right", "1.0", "alice", "a1@0"),
        ("3", "cant_tell", "", "bob", "a2@0"),
    ]
    data = client.get("/api/export", params={"kind": "trajectories", "format": "json"}).json()
    assert [(d["episode_id"], d["label"], d["annotator"], d["dataset"]) for d in data] == [
        ("toy-v0:1", "noisy", "eve", "data/toy-v0")
    ]
    counts = export_labels(path, tmp_path / "all.json")
    assert counts == {"preferences": 2, "trajectories": 1}
    both = json.loads((tmp_path / "all.json").read_text())
    assert both["preferences"][0]["answer"] == "right" and both["trajectories"][0]["label"] == "noisy"
    assert export_labels(path, tmp_path / "t.csv", kind="trajectories") == {"trajectories": 1}
    with pytest.raises(ValueError, match=".csv or .json"):
        export_labels(path, tmp_path / "labels.txt")


def test_the_cli_exports_and_checks_its_arguments(env, tmp_path, capsys):
    from sb3_skip.cli.main import main

    client, path = env
    client.post("/api/preferences/2/answer", json={"answer": "left", "annotator": "alice"}, headers=AUTH)
    assert main(["label", "--store", str(path), "--export", str(tmp_path / "p.csv")]) == 0
    assert "1 preferences" in capsys.readouterr().out
    assert (tmp_path / "p.csv").read_text().splitlines()[1].startswith("2,run-a,")
    assert main(["label", "--store", str(tmp_path / "missing.db"), "--export", str(tmp_path / "x.csv")]) == 2
    assert "No label store" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["label", "--store", str(path), "--port", "0"])


def test_a_chunked_body_is_refused_once_it_passes_the_limit_without_reading_the_rest(env):
    # No Content-Length: 8 MB offered in 1 KB chunks. The app must stop reading after the limit.
    import asyncio

    from sb3_skip.labelling.app import MAX_BODY_BYTES

    client, db = env
    chunk, offered, pulled, sent = b"x" * 1024, 8 * 1024, [], []

    async def receive():
        pulled.append(len(chunk))
        return {"type": "http.request", "body": chunk, "more_body": len(pulled) < offered}

    async def send(message):
        sent.append(message)

    headers = [(b"host", b"127.0.0.1"), (b"content-type", b"application/json"), (b"transfer-encoding", b"chunked")]
    headers.append((TOKEN_HEADER.lower().encode(), client.app.state.token.encode()))
    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": "POST",
        "scheme": "http",
        "path": "/api/preferences/2/answer",
        "raw_path": b"/api/preferences/2/answer",
        "query_string": b"",
        "root_path": "",
        "headers": headers,
        "client": ("127.0.0.1", 5000),
        "server": ("127.0.0.1", 8000),
    }
    asyncio.run(client.app(scope, receive, send))
    assert sent[0]["type"] == "http.response.start" and sent[0]["status"] == 413
    assert sum(pulled) <= MAX_BODY_BYTES + len(chunk)  # 5 of the 8,192 chunks
    assert PreferenceStore(db).counts()["answered"] == 0
    # A chunked body within the limit still reaches the endpoint whole.
    response = client.post(
        "/api/preferences/2/answer",
        content=iter([b'{"answer": "le', b'ft", "annotator": "ann"}']),
        headers={**AUTH, "Content-Type": "application/json"},
    )
    assert response.status_code == 200, response.text
    assert PreferenceStore(db).counts()["answered"] == 1
