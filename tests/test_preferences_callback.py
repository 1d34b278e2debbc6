"""The preference callback: sessions, relabelling (wrap-around included), no true-reward leak, resume, errors."""

import numpy as np
import pytest
import torch as th
from fakes import FakeSkillEnv
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure

from sb3_skip.feedback.preference_store import PreferenceStore
from sb3_skip.preferences.callback import PreferenceCallback, relabel_replay_buffer
from sb3_skip.preferences.reward_model import RewardEnsemble
from sb3_skip.preferences.reward_wrapper import PreferenceRewardWrapper

NET = {"hidden": 32, "n_layers": 2}


def _env(state_dir, **wrapper_kwargs):
    return PreferenceRewardWrapper(
        FakeSkillEnv(), reward_model_path=state_dir / "reward_model.pt", seed=0, **NET, **wrapper_kwargs
    )


def _agent(state_dir, buffer_size=60, seed=0, **wrapper_kwargs):
    model = SAC(
        "MlpPolicy",
        _env(state_dir, **wrapper_kwargs),
        buffer_size=buffer_size,
        learning_starts=20,
        batch_size=16,
        policy_kwargs={"net_arch": [32, 32]},
        seed=seed,
        device="cpu",
    )
    model.set_logger(configure(str(state_dir / "log"), ["csv"]))
    return model


def _callback(state_dir, **kwargs):
    settings = dict(
        teacher="scripted",
        label_budget=30,
        query_batch=6,
        session_every=30,
        first_session=20,
        sampling="disagreement",
        max_epochs=30,
        subtasks="m",
        task="fake",
        state_dir=state_dir,
        seed=0,
        **NET,
    )
    settings.update(kwargs)
    return PreferenceCallback(**settings)


def _buffer_predictions(model, reward_model):
    buffer = model.replay_buffer
    rows = buffer.buffer_size if buffer.full else buffer.pos
    return buffer.rewards[:rows], reward_model.transition_rewards(buffer.observations[:rows], buffer.actions[:rows])


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_sessions_train_relabel_and_every_stored_reward_is_the_learned_one(tmp_path):
    model = _agent(tmp_path)
    callback = _callback(tmp_path)
    model.learn(15, callback=callback)  # before the first session: the initial model's rewards only
    stored, learned = _buffer_predictions(model, RewardEnsemble(59, 10, seed=0, **NET))
    np.testing.assert_allclose(stored, learned, atol=1e-5)
    assert callback.sessions == 0 and callback.reward_model.version == 0
    model.learn(135, callback=callback, reset_num_timesteps=False)
    assert callback.sessions >= 4 and 0 < callback.labels_used <= callback.queries_asked <= 30
    assert callback.reward_model.version >= 1 and callback.last_train is not None
    assert model.get_env().get_attr("reward_model_version") == [callback.reward_model.version]
    assert model.replay_buffer.full  # 150 steps in a 60-row buffer: wrapped around
    stored, learned = _buffer_predictions(model, callback.reward_model)
    np.testing.assert_allclose(stored, learned, atol=1e-5)  # relabelled rows and rows stored since alike
    assert not np.isin(stored, [0.0, 1.0]).any()  # no true (0 / 1) task reward in the buffer
    store = PreferenceStore(tmp_path / "preferences.db")
    assert len(store) == callback.queries_asked and store.counts()["open"] == 0
    columns = open(tmp_path / "log" / "progress.csv").readline().strip().split(",")
    for key in (
        "preferences/labels",
        "preferences/reward_accuracy",
        "preferences/true_reward_corr",
        "preferences/sessions",
        "preferences/relabelled",
    ):
        assert key in columns, key
    assert (tmp_path / "state.pt").is_file() and not list(tmp_path.glob(".*.tmp"))


def test_a_relabel_changes_every_valid_row_wrapped_part_included():
    obs_space = spaces.Box(-np.inf, np.inf, (4,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    model = RewardEnsemble(4, 2, hidden=16, seed=0)
    rng = np.random.default_rng(0)
    full = ReplayBuffer(10, obs_space, action_space, n_envs=2)  # 5 rows of 2 envs
    for _ in range(7):  # 7 > 5 rows: rows 0-1 were overwritten after wrapping around
        full.add(
            rng.normal(size=(2, 4)), rng.normal(size=(2, 4)), rng.uniform(-1, 1, (2, 2)), np.full(2, -99.0), np.zeros(2), [{}, {}]
        )
    assert full.full and full.pos == 2 and full.rewards.shape == (5, 2)
    assert relabel_replay_buffer(full, model, action_space, chunk_rows=2) == 10
    assert (full.rewards != -99.0).all()
    np.testing.assert_allclose(full.rewards, model.transition_rewards(full.observations, full.actions), atol=1e-6)
    partial = ReplayBuffer(10, obs_space, action_space, n_envs=2)
    for _ in range(3):
        partial.add(
            rng.normal(size=(2, 4)), rng.normal(size=(2, 4)), rng.uniform(-1, 1, (2, 2)), np.full(2, -99.0), np.zeros(2), [{}, {}]
        )
    assert relabel_replay_buffer(partial, model, action_space) == 6
    assert (partial.rewards[:3] != -99.0).all() and (partial.rewards[3:] == 0.0).all()  # only valid rows


class Interrupt(BaseCallback):
    def __init__(self, at):
        super().__init__()
        self.at = at

    def _on_step(self):
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt  # like a killed run: no on_training_end, the last saved state counts
        return True


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_an_interrupted_run_resumes_with_the_same_labels_and_reward_model(tmp_path):
    first = _callback(tmp_path)
    model = _agent(tmp_path, buffer_size=500)
    with pytest.raises(KeyboardInterrupt):
        model.learn(200, callback=[first, Interrupt(75)])
    assert first.sessions == 2 and first.labels_used > 0  # sessions at 20 and 50, saved after each
    resumed = _callback(tmp_path, seed=123)  # a new process would build a fresh callback
    assert not resumed.resumed
    again = _agent(tmp_path, buffer_size=500, seed=1)
    resumed.init_callback(again)
    assert resumed.resumed and resumed.sessions == first.sessions and resumed.queries_asked == first.queries_asked
    for key, value in first.labels.arrays().items():
        np.testing.assert_array_equal(resumed.labels.arrays()[key], value)
    for a, b in zip(first.reward_model.members.parameters(), resumed.reward_model.members.parameters()):
        assert th.equal(a, b)
    assert resumed.reward_model.version == first.reward_model.version
    assert resumed.next_session_at == 80 and resumed.rng.bit_generator.state == first.rng.bit_generator.state
    x, z = np.ones((3, 59)), np.zeros((3, 10))
    np.testing.assert_array_equal(resumed.reward_model.predict(x, z), first.reward_model.predict(x, z))
    again.learn(60, callback=resumed)
    assert resumed.sessions > first.sessions and resumed.labels_used > first.labels_used
    assert again.get_env().get_attr("reward_model_version") == [resumed.reward_model.version]
    with pytest.raises(ValueError, match="other preference settings"):
        _callback(tmp_path, teacher="mistake").init_callback(_agent(tmp_path))


def test_clear_errors():
    with pytest.raises(ValueError, match="valid teachers are"):
        PreferenceCallback(teacher="bob")
    with pytest.raises(ValueError, match="valid schemes are"):
        PreferenceCallback(sampling="best")
    with pytest.raises(ValueError, match="query_batch >= 1"):
        PreferenceCallback(query_batch=0)


def test_a_training_env_without_the_reward_wrapper_is_refused(tmp_path):
    model = SAC("MlpPolicy", FakeSkillEnv(), buffer_size=100, learning_starts=5, policy_kwargs={"net_arch": [8]}, device="cpu")
    with pytest.raises(RuntimeError, match="PreferenceRewardWrapper"):
        model.learn(5, callback=_callback(tmp_path))


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_two_subprocess_envs_share_each_new_model_and_the_buffer_matches_it(tmp_path):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    def make():
        # A forked child must not use the OpenMP pool the parent already started (it deadlocks).
        th.set_num_threads(1)
        return _env(tmp_path)

    venv = SubprocVecEnv([make] * 2, start_method="fork")
    model = SAC(
        "MlpPolicy",
        venv,
        buffer_size=80,
        learning_starts=20,
        batch_size=16,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
    )
    callback = _callback(tmp_path, session_every=20)
    model.learn(120, callback=callback)  # 60 rows of 2 envs in a 40-row buffer: wrapped around
    assert model.replay_buffer.full and model.replay_buffer.rewards.shape == (40, 2)
    assert callback.reward_model.version >= 2
    assert venv.get_attr("reward_model_version") == [callback.reward_model.version] * 2
    stored, learned = _buffer_predictions(model, callback.reward_model)
    np.testing.assert_allclose(stored, learned, atol=1e-5)
    venv.close()


@pytest.mark.timeout(300)
def test_the_human_teachers_answers_arrive_through_the_store_without_blocking(tmp_path):
    model = _agent(tmp_path)
    callback = _callback(tmp_path, teacher="human", label_budget=12)
    model.learn(40, callback=callback)  # sessions at 20 (6 queries posted) and at 50 not yet
    store = PreferenceStore(tmp_path / "preferences.db")
    assert callback.queries_asked == 6 and callback.labels_used == 0 and callback.reward_model.version == 0
    open_queries = store.open_queries(task="fake")
    assert len(open_queries) == 6
    for query, label in zip(open_queries[:4], (1.0, 0.0, 0.5, None)):  # a person answers (one skips)
        store.answer(query.id, label, annotator="alice")
    model.learn(20, callback=callback, reset_num_timesteps=False)  # session at 50 collects them
    assert callback.labels_used == 3 and callback.reward_model.version == 1 and callback.queries_asked == 12
    assert len(store.open_queries(task="fake")) == 2 + 6
    stored, learned = _buffer_predictions(model, callback.reward_model)
    np.testing.assert_allclose(stored, learned, atol=1e-5)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_pseudo_labels_draw_their_pool_per_query_and_a_resumed_run_keeps_it(tmp_path):
    surf = {"pseudo_label_threshold": 0.9, "unlabelled_ratio": 4, "crop": 2}
    callback = _callback(tmp_path, **surf)
    model = _agent(tmp_path, buffer_size=500)
    model.learn(60, callback=callback)  # sessions at 20 and 50
    assert callback.sessions == 2 and callback.queries_asked > 0
    assert len(callback.unlabelled) == 4 * callback.queries_asked
    assert callback.reward_model.version >= 1  # trained with the pool (and crops)
    resumed = _callback(tmp_path, **surf)
    resumed.init_callback(_agent(tmp_path, buffer_size=500))
    assert resumed.resumed
    for key, value in callback.unlabelled.arrays().items():
        np.testing.assert_array_equal(resumed.unlabelled.arrays()[key], value)
    with pytest.raises(ValueError, match="other preference settings"):
        _callback(tmp_path).init_callback(_agent(tmp_path))  # the same state without SURF's settings
    with pytest.raises(ValueError, match="would cut every skill transition"):
        _callback(tmp_path / "other", crop=5)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_the_exploration_bonus_swaps_in_a_bonus_buffer_that_the_sessions_relabel(tmp_path):
    from sb3_skip.preferences.replay import PreferenceReplayBuffer

    model = _agent(tmp_path, buffer_size=500, record_disagreement=True)
    callback = _callback(tmp_path, exploration_bonus=0.05, exploration_decay=0.01, hybrid_replay_share=0.5)
    model.learn(60, callback=callback)
    buffer = model.replay_buffer
    assert isinstance(buffer, PreferenceReplayBuffer) and buffer.pos == 60 and buffer.recent_share == 0.5
    assert buffer.bonus_scale == pytest.approx(0.05 * 0.99**60)
    # The last session relabelled every row's bonus with that model's disagreement; later rows came from the wrapper.
    expected = callback.reward_model.disagreement(buffer.observations[:60], buffer.actions[:60])
    np.testing.assert_allclose(buffer.bonuses[:60], expected, rtol=1e-4, atol=1e-6)
    assert (buffer.bonuses[:60] > 0).all()
    plain = _agent(tmp_path / "plain")  # its wrapper does not record the disagreement
    with pytest.raises(ValueError, match="record_disagreement=True"):
        plain.learn(5, callback=_callback(tmp_path / "plain", exploration_bonus=0.05))
