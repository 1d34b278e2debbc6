"""Training with the human teacher while people answer in the app: nobody waits, answers update the reward.

Also the two knobs of a late-answering teacher in the preference callback: looking for new answers
between sessions (``answer_poll_every``) and waiting once for ``min_answers`` before the first update.
"""

import threading
import time

import httpx
import numpy as np
import pytest
from fakes import FakeSkillEnv
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure

from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.labelling.app import create_app
from sb3_skip.labelling.auth import TOKEN_HEADER
from sb3_skip.labelling.clips import ClipSettings
from sb3_skip.labelling.server import ServerThread
from sb3_skip.labelling.worker import start_worker_process
from sb3_skip.preferences.callback import PreferenceCallback
from sb3_skip.preferences.reward_wrapper import PreferenceRewardWrapper

NET = {"hidden": 32, "n_layers": 2}
TOKEN = "trainer-test-token-0123456789"


def _agent(state_dir):
    env = PreferenceRewardWrapper(FakeSkillEnv(), reward_model_path=state_dir / "reward_model.pt", seed=0, **NET)
    model = SAC(
        "MlpPolicy",
        env,
        buffer_size=400,
        learning_starts=20,
        batch_size=16,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
    )
    model.set_logger(configure(str(state_dir / "log"), ["csv"]))
    return model


def _callback(state_dir, **kwargs):
    settings = dict(
        teacher="human",
        label_budget=12,
        query_batch=6,
        session_every=30,
        first_session=20,
        sampling="uniform",
        max_epochs=20,
        subtasks="m",
        task="KitchenMicrowave-v0",
        state_dir=state_dir,
        seed=0,
        **NET,
    )
    settings.update(kwargs)
    return PreferenceCallback(**settings)


def _buffer_matches_model(model, reward_model):
    buffer = model.replay_buffer
    rows = buffer.buffer_size if buffer.full else buffer.pos
    np.testing.assert_allclose(
        buffer.rewards[:rows], reward_model.transition_rewards(buffer.observations[:rows], buffer.actions[:rows]), atol=1e-5
    )


class ScriptedClient(threading.Thread):
    """An annotator that answers every ready query through the HTTP API: right when the id is even, else left."""

    def __init__(self, url: str):
        super().__init__(daemon=True)
        self.url, self.stop, self.answered, self.errors = url, threading.Event(), [], []

    def run(self):
        with httpx.Client(base_url=self.url, timeout=10) as client:
            while not self.stop.is_set():
                try:
                    items = client.get("/api/preferences/next", params={"limit": 10}).json()["items"]
                    for item in items:
                        answer = "right" if item["id"] % 2 == 0 else "left"
                        response = client.post(
                            f"/api/preferences/{item['id']}/answer",
                            headers={TOKEN_HEADER: TOKEN},
                            json={"answer": answer, "annotator": "scripted-client"},
                        )
                        if response.status_code != 200:
                            self.errors.append(response.text)
                        else:
                            self.answered.append((item["id"], answer))
                except httpx.HTTPError as error:
                    self.errors.append(repr(error))
                self.stop.wait(0.1)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_the_trainer_keeps_training_while_a_client_answers_through_the_api_and_the_reward_model_learns(tmp_path):
    state_dir = tmp_path / "prefs"
    # Segments of 2 skills (3-frame clips) and 2 sessions of 4 queries keep the test short.
    model = _agent(state_dir)
    callback = _callback(state_dir, answer_poll_every=10, segment_length=2, label_budget=8, query_batch=4)
    store_path = state_dir / "preferences.db"
    settings = ClipSettings(width=32, height=32)
    # Rendering runs in its own process, as in `sb3-skip label`.
    worker = start_worker_process(store_path, tmp_path / "clips", settings, poll_s=0.05)
    try:
        # Nobody is answering yet: the first session posts its queries and training goes straight on.
        start = time.monotonic()
        model.learn(40, callback=callback)
        assert callback.sessions == 1 and callback.queries_asked == 4 and callback.reward_model.version == 0
        assert time.monotonic() - start < 60
        assert PreferenceStore(store_path).progress()[0]["label_budget"] == 8
        app = create_app(store_path, tmp_path / "clips", settings, token=TOKEN)
        with ServerThread(app) as server:
            client = ScriptedClient(server.url)
            client.start()
            deadline = time.monotonic() + 150
            while time.monotonic() < deadline:
                model.learn(10, callback=callback, reset_num_timesteps=False)
                if callback.queries_asked == 8 and callback.labels_used == 8:
                    break
            client.stop.set()
            client.join(10)
    finally:
        worker.stop()
    assert not client.errors, client.errors
    store = PreferenceStore(store_path)
    assert store.counts() == {"open": 0, "answered": 8, "skipped": 0}
    assert callback.labels_used == 8 and len(client.answered) == 8
    for query_id, answer in client.answered:
        stored = store.get_answer(query_id)
        assert stored.annotator == "scripted-client" and stored.label == (1.0 if answer == "right" else 0.0)
    # The answers trained the reward model, every env uses it, and the whole buffer carries its rewards.
    assert callback.reward_model.version >= 2 and callback.last_train is not None
    assert model.get_env().get_attr("reward_model_version") == [callback.reward_model.version]
    _buffer_matches_model(model, callback.reward_model)
    # The labels it learned from are the client's answers (right = 1, left = 0).
    rights = sum(answer == "right" for _, answer in client.answered)
    assert callback.labels.arrays()["labels"].sum() == rights and 0 < rights < 8


def test_answers_between_sessions_are_picked_up_without_waiting_for_the_next_session(tmp_path):
    model, callback = _agent(tmp_path), _callback(tmp_path, answer_poll_every=5)
    model.learn(22, callback=callback)  # the session at 20 posts 6 queries; the next is at 50
    store = PreferenceStore(tmp_path / "preferences.db")
    for query, label in zip(store.open_queries(), (1.0, 0.0, None)):
        store.answer(query.id, label, annotator="alice")
    model.learn(6, callback=callback, reset_num_timesteps=False)  # a look at 25
    assert callback.sessions == 1 and callback.labels_used == 2 and callback.reward_model.version == 1
    _buffer_matches_model(model, callback.reward_model)
    assert model.get_env().get_attr("reward_model_version") == [1]


@pytest.mark.slow
def test_the_trainer_can_wait_once_for_a_minimum_of_answers_before_the_first_update(tmp_path):
    model, callback = _agent(tmp_path), _callback(tmp_path, min_answers=4, answer_wait_poll=0.05, answer_wait_timeout=120)
    store = PreferenceStore(tmp_path / "preferences.db")

    def annotate():
        while len(store.open_queries()) < 6:
            time.sleep(0.05)
        time.sleep(0.5)
        for query, label in zip(store.open_queries(), (1.0, None, 0.0, 0.5, 1.0)):  # one skip: 4 labels
            store.answer(query.id, label, annotator="bob")
            time.sleep(0.05)

    person = threading.Thread(target=annotate, daemon=True)
    person.start()
    model.learn(22, callback=callback)
    person.join(10)
    assert callback.waited_s >= 0.5
    assert callback.reward_model.version == 1 and callback.labels_used >= 4  # the first update had the minimum
    assert callback.sessions == 1


def test_the_wait_for_a_minimum_gives_up_after_its_timeout_and_training_goes_on(tmp_path):
    model, callback = _agent(tmp_path), _callback(tmp_path, min_answers=3, answer_wait_poll=0.05, answer_wait_timeout=0.3)
    model.learn(22, callback=callback)
    assert 0.3 <= callback.waited_s < 5 and callback.reward_model.version == 0
    waited = callback.waited_s
    model.learn(40, callback=callback, reset_num_timesteps=False)  # the session at 50 does not wait again
    assert callback.sessions == 2 and callback.waited_s == waited
    with pytest.raises(ValueError, match="min_answers"):
        _callback(tmp_path, min_answers=-1)
    with pytest.raises(ValueError, match="answer_poll_every"):
        _callback(tmp_path, answer_poll_every=0)
