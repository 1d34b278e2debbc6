"""Skill extraction: classifier, per-window weighting, checkpoints, resume and clear errors."""

import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from sb3_skip.data.dataset import write_dataset
from sb3_skip.envs.episode import EpisodeRecord
from sb3_skip.envs.kitchen import POSITION_OBS_INDICES
from sb3_skip.skills import (
    ExtractionConfig,
    SkillCheckpoint,
    SkillExtractor,
    SkillModel,
    SkillModelConfig,
    extract_skills,
)

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


def _episode(rng: np.random.Generator, source: str, steps: int = 40) -> EpisodeRecord:
    """Expert-like episodes act smoothly, random ones uniformly at random."""
    if source == "expert":
        phase = rng.uniform(0, 2 * np.pi, size=9)
        t = np.arange(steps)[:, None]
        actions = 0.3 * np.sin(0.2 * t + phase)
    else:
        actions = rng.uniform(-1, 1, size=(steps, 9))
    # The state holds the last action as "velocity", plus small noise: only behaviour tells the sources apart.
    observations = rng.normal(0, 0.01, size=(steps + 1, 59))
    observations[1:, 9:18] += actions
    return EpisodeRecord(
        observations=observations,
        actions=actions,
        rewards=np.zeros(steps),
        qpos=np.zeros((steps + 1, 30)),
        qvel=np.zeros((steps + 1, 29)),
        source=source,
        subtasks_attempted=["microwave"] if source == "expert" else [],
    )


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    rng = np.random.default_rng(0)
    records = [_episode(rng, "expert") for _ in range(20)] + [_episode(rng, "random") for _ in range(20)]
    return write_dataset(records, tmp_path_factory.mktemp("data") / "tiny-skills-v0")


def _config(tmp_path, dataset, **kwargs) -> ExtractionConfig:
    defaults = dict(
        dataset=str(dataset),
        out=str(tmp_path / "skills.pt"),
        steps=30,
        classifier_steps=150,
        batch_size=32,
        label_fraction=0.5,
        checkpoint_freq=10,
        log_freq=10,
        progress=False,
    )
    defaults.update(kwargs)
    return ExtractionConfig(**defaults)


@pytest.mark.slow
@pytest.mark.parametrize("inputs", ["actions", "window"])
def test_classifier_separates_the_two_sources(tmp_path, tiny_dataset, inputs):
    extractor = SkillExtractor(_config(tmp_path, tiny_dataset, classifier_input=inputs))
    extractor.train_classifier()
    assert extractor.metrics["labels"]["structured"] > 0 and extractor.metrics["labels"]["noisy"] > 0
    assert extractor.metrics["classifier_accuracy_unlabelled"] >= 0.95
    states, actions, episodes = extractor.sampler.sample(200, np.random.default_rng(1))
    weights = extractor.window_weights(states, actions).numpy()
    expert = np.array([extractor.sampler.sources[e] == "expert" for e in episodes])
    assert weights[expert].mean() > 0.8 and weights[~expert].mean() < 0.2


@pytest.mark.slow
def test_weighted_sampling_fills_batches_with_structured_windows_and_corrects_their_weight(tmp_path, tiny_dataset):
    uniform = SkillExtractor(_config(tmp_path / "u", tiny_dataset, sampling="uniform"))
    weighted = SkillExtractor(_config(tmp_path / "w", tiny_dataset, batch_size=256))
    for extractor in (uniform, weighted):
        extractor.train_classifier()
    assert uniform.trajectory_weights is None
    expert = np.array([source == "expert" for source in weighted.sampler.sources])
    assert weighted.trajectory_weights[expert].min() > 0.5 and weighted.trajectory_weights[~expert].max() < 0.5

    _, _, _, chosen = uniform.sample_batch()
    assert expert[chosen].mean() < 0.8
    states, actions, weights, chosen = weighted.sample_batch()
    assert expert[chosen].mean() > 0.9
    # Importance correction: the window's classifier weight over its trajectory's sampling weight.
    expected = weighted.window_weights(states, actions) / th.as_tensor(weighted.trajectory_weights[chosen], dtype=th.float32)
    th.testing.assert_close(weights, expected)
    assert np.isfinite(weighted.train_step()["loss"])


def _grads(model, loss):
    model.zero_grad()
    loss.backward()
    return [p.grad.clone() if p.grad is not None else th.zeros_like(p) for p in model.parameters()]


def test_a_window_of_weight_zero_contributes_no_gradient():
    th.manual_seed(0)
    model = SkillModel(SkillModelConfig(obs_dim=59, action_dim=9))
    states, actions = th.randn(4, 11, 59), th.rand(4, 10, 9) * 2 - 1
    weights = th.tensor([1.0, 0.5, 0.0, 1.0])

    def weighted(states, actions, seed=0):
        terms = model.losses(states, actions, generator=th.Generator().manual_seed(seed))
        return (weights * model.window_loss(terms)).mean()

    before = _grads(model, weighted(states, actions))
    changed_states, changed_actions = states.clone(), actions.clone()
    changed_states[2] = 100 * th.randn(11, 59)
    changed_actions[2] = -actions[2]
    after = _grads(model, weighted(changed_states, changed_actions))
    for a, b in zip(before, after):
        th.testing.assert_close(a, b)


def test_the_prior_term_is_weighted_per_window():
    th.manual_seed(0)
    model = SkillModel(SkillModelConfig(obs_dim=59, action_dim=9))
    states, actions = th.randn(2, 11, 59), th.rand(2, 10, 9) * 2 - 1
    gen = lambda: th.Generator().manual_seed(3)  # noqa: E731

    def prior_term():
        return model.losses(states, actions, generator=gen())["prior"]

    weighted = _grads(model.prior, (th.tensor([1.0, 0.0]) * prior_term()).mean())
    only_first = _grads(model.prior, prior_term()[0] / 2)
    for a, b in zip(weighted, only_first):
        th.testing.assert_close(a, b)
    # mean(w) * mean(prior) (the released code's slip) would differ:
    slip = _grads(model.prior, th.tensor([1.0, 0.0]).mean() * prior_term().mean())
    assert any(not th.allclose(a, b) for a, b in zip(weighted, slip))


@pytest.mark.slow
def test_the_actions_classifier_does_not_look_at_states(tmp_path, tiny_dataset):
    scores = {}
    for inputs in ("actions", "window"):
        extractor = SkillExtractor(_config(tmp_path, tiny_dataset, classifier_input=inputs, out=str(tmp_path / f"{inputs}.pt")))
        extractor.train_classifier()
        states, actions, _ = extractor.sampler.sample(64, np.random.default_rng(2))
        scrambled = states + th.randn(states.shape, generator=th.Generator().manual_seed(0))
        scores[inputs] = (extractor.window_weights(states, actions), extractor.window_weights(scrambled, actions))
    th.testing.assert_close(*scores["actions"])
    assert (scores["window"][0] - scores["window"][1]).abs().max() > 1e-3


@pytest.mark.slow
def test_extract_writes_a_checkpoint_that_round_trips(tmp_path, tiny_dataset):
    checkpoint = extract_skills(_config(tmp_path, tiny_dataset))
    loaded = SkillCheckpoint.load(tmp_path / "skills.pt")
    assert loaded.config == checkpoint.config
    np.testing.assert_allclose(loaded.normalizer.mean, checkpoint.normalizer.mean)
    assert loaded.info["metrics"]["classifier_accuracy_unlabelled"] >= 0.95
    assert "torch" in loaded.info["versions"] and loaded.info["extraction"]["weighting"] == "skip"
    state, z = th.randn(5, 59), th.randn(5, 10)
    with th.no_grad():
        th.testing.assert_close(loaded.model.decoder.act(state, z), checkpoint.model.decoder.act(state, z))
        th.testing.assert_close(loaded.model.prior(state)[0], checkpoint.model.prior(state)[0])
        window = th.randn(2, 11, 59), th.rand(2, 10, 9)
        th.testing.assert_close(loaded.classifier(*window), checkpoint.classifier(*window))
    assert loaded.classifier.inputs == checkpoint.classifier.inputs == "actions"
    assert loaded.config.decoder_state == POSITION_OBS_INDICES  # the default: joint positions only
    assert (tmp_path / "skills.pt.run" / "logs" / "progress.csv").is_file()
    assert loaded.latent_scale is not None and loaded.latent_scale.shape == (10,)
    assert loaded.prior_divergence == checkpoint.prior_divergence and loaded.prior_divergence > 0


@pytest.mark.slow
def test_skill_statistics_are_weighted_like_the_loss(tmp_path, tiny_dataset):
    checkpoint = extract_skills(_config(tmp_path, tiny_dataset))
    velocity = slice(9, 18)
    # Expert "velocities" have std about 0.21, uniform random ones about 0.58: the classifier needs
    # all the data, the skill model's statistics follow the windows its loss weights.
    assert checkpoint.classifier_normalizer.std[velocity].mean() > 0.4
    assert checkpoint.normalizer.std[velocity].mean() < 0.3
    loaded = SkillCheckpoint.load(tmp_path / "skills.pt")
    np.testing.assert_allclose(loaded.classifier_normalizer.std, checkpoint.classifier_normalizer.std)
    unweighted = extract_skills(_config(tmp_path, tiny_dataset, weighting="none", out=str(tmp_path / "none.pt")))
    assert unweighted.normalizer.std[velocity].mean() > 0.4 and unweighted.classifier_normalizer is None


@pytest.mark.slow
def test_an_interrupted_extraction_resumes(tmp_path, tiny_dataset, monkeypatch):
    crashing = SkillExtractor(_config(tmp_path, tiny_dataset, steps=40))
    original = crashing.train_step

    def crash_at_step_25():
        if crashing.step == 25:
            raise KeyboardInterrupt
        return original()

    monkeypatch.setattr(crashing, "train_step", crash_at_step_25)
    with pytest.raises(KeyboardInterrupt):
        crashing.run()
    assert not (tmp_path / "skills.pt").exists()  # no final checkpoint from a crashed run
    resumed = SkillExtractor(_config(tmp_path, tiny_dataset, steps=40))
    assert resumed.try_resume() and resumed.step == 20  # the last periodic state (every 10 steps)
    checkpoint = SkillExtractor(_config(tmp_path, tiny_dataset, steps=40)).run()
    assert checkpoint.info["resumed"] and (tmp_path / "skills.pt").is_file()
    with pytest.raises(ValueError, match="other settings"):
        SkillExtractor(_config(tmp_path, tiny_dataset, steps=40, beta=1e-2)).run()
    with pytest.raises(ValueError, match="other settings"):
        SkillExtractor(_config(tmp_path, tiny_dataset, steps=40, hidden=64)).run()
    # A state saved before a setting existed resumes when the setting is at its default.
    state_path = resumed.state_path
    state = th.load(state_path, weights_only=False)
    del state["key"]["hidden"]
    th.save(state, state_path)
    assert SkillExtractor(_config(tmp_path, tiny_dataset, steps=40)).try_resume()
    # A damaged state file is refused with what to do, not a traceback from inside torch.
    state_path.write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="not a readable extraction state.*delete"):
        SkillExtractor(_config(tmp_path, tiny_dataset, steps=40)).try_resume()


def test_the_width_of_the_skill_model_is_a_setting(tmp_path, tiny_dataset):
    wide = SkillExtractor(_config(tmp_path, tiny_dataset, hidden=32))
    assert wide.model_config.hidden == 32 and wide.model.decoder.net[0].out_features == 32
    with pytest.raises(ValueError, match="--hidden"):
        _config(tmp_path, tiny_dataset, hidden=0)


@pytest.mark.slow
def test_other_weightings_and_models_train(tmp_path, tiny_dataset):
    for kwargs in (
        dict(weighting="none"),
        dict(weighting="exp", temperature=0.5),
        dict(kind="flat"),
        dict(decoder="open_loop", weighting="none", expert_only=True),
    ):
        out = tmp_path / f"{len(list(tmp_path.iterdir()))}.pt"
        checkpoint = extract_skills(_config(tmp_path, tiny_dataset, out=str(out), steps=5, **kwargs))
        assert SkillCheckpoint.load(out).config == checkpoint.config


def test_a_label_fraction_with_one_class_only_is_refused(tmp_path):
    rng = np.random.default_rng(0)
    records = [_episode(rng, "expert") for _ in range(19)] + [_episode(rng, "random")]
    dataset = write_dataset(records, tmp_path / "lopsided-v0")
    with pytest.raises(ValueError, match="no noisy example"):
        extract_skills(_config(tmp_path, dataset, label_fraction=0.05))


def test_bad_settings_and_incompatible_checkpoints(tmp_path, tiny_dataset):
    with pytest.raises(ValueError, match="--weighting"):
        _config(tmp_path, tiny_dataset, weighting="softmax")
    with pytest.raises(ValueError, match="expert-only"):
        _config(tmp_path, tiny_dataset, expert_only=True)
    checkpoint = extract_skills(_config(tmp_path, tiny_dataset, steps=2))
    checkpoint.check_compatible(spaces.Box(-1, 1, (59,)), spaces.Box(-1, 1, (9,)))
    with pytest.raises(ValueError, match=r"observation size \(60,\) != \(59,\).*action size \(7,\) != \(9,\)"):
        checkpoint.check_compatible(spaces.Box(-1, 1, (60,)), spaces.Box(-1, 1, (7,)))
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable skill checkpoint"):
        SkillCheckpoint.load(tmp_path / "junk.pt")


def test_cli_extract(tmp_path, tiny_dataset, capsys):
    from sb3_skip.cli.main import main

    out = tmp_path / "cli-skills.pt"
    argv = [
        "extract",
        "--dataset",
        str(tiny_dataset),
        "--out",
        str(out),
        "--steps",
        "5",
        "--classifier-steps",
        "100",
        "--label-fraction",
        "0.5",
        "--batch-size",
        "16",
    ]
    assert main(argv) == 0
    assert "classifier accuracy" in capsys.readouterr().out and out.is_file()
    assert main(["extract", "--dataset", str(tmp_path / "missing-v0"), "--out", str(out)]) == 2
    assert "error:" in capsys.readouterr().err


def test_prior_skills_execute_in_the_kitchen(tmp_path, tiny_dataset):
    from sb3_skip.envs import SUBTASKS, KitchenTaskEnv
    from sb3_skip.skills.execution import SkillDecoder, rollout_prior_skills

    # One Gaussian: its deterministic skill is the mean the std scale widens about.
    checkpoint = extract_skills(_config(tmp_path, tiny_dataset, steps=2, weighting="none", prior_components=1))
    env = KitchenTaskEnv(SUBTASKS)
    decoder = SkillDecoder(checkpoint)
    result = rollout_prior_skills(env, decoder, seed=0, max_steps=25)
    again = rollout_prior_skills(env, decoder, seed=0, max_steps=25)
    assert result.steps == 25 and result.object_displacement >= 0
    assert again.object_displacement == result.object_displacement  # seeded
    z = decoder.sample_prior(np.zeros(59), np.random.default_rng(0))
    decoder.start(z)
    action = decoder.action(np.zeros(59), 0)
    assert action.shape == (9,) and np.all(np.abs(action) <= 1)
    # The std scale widens the samples about the same mean (the same normal draws, times 3).
    mean = decoder.sample_prior(np.zeros(59), np.random.default_rng(0), deterministic=True)
    wide = decoder.sample_prior(np.zeros(59), np.random.default_rng(0), std_scale=3.0)
    np.testing.assert_allclose(wide - mean, 3.0 * (z - mean), rtol=1e-4, atol=1e-6)
    with pytest.raises(ValueError, match="prior_std_scale"):
        rollout_prior_skills(env, decoder, seed=0, max_steps=25, prior_std_scale=0.0)
    # A given first skill is what runs first: the same as executing it by hand from the same reset.
    given = np.full(checkpoint.config.latent_dim, 0.5, dtype=np.float32)
    rollout_prior_skills(env, decoder, seed=0, max_steps=decoder.horizon, first_skills=[given])
    after_given = env.unwrapped.data.qpos.copy()
    obs, _ = env.reset(seed=0)
    decoder.start(given)
    for k in range(decoder.horizon):
        obs, *_ = env.step(decoder.action(obs, k))
    np.testing.assert_array_equal(env.unwrapped.data.qpos, after_given)
    rollout_prior_skills(env, decoder, seed=0, max_steps=decoder.horizon)
    assert not np.array_equal(env.unwrapped.data.qpos, after_given)


def test_labels_given_by_a_person_are_read_from_the_store(tmp_path, tiny_dataset):
    from sb3_skip.feedback import TrajectoryLabelStore

    store = TrajectoryLabelStore(tmp_path / "human.db")
    store.add_many(
        [
            ("tiny-skills-v0:0", "structured"),
            ("tiny-skills-v0:1", "structured"),
            ("tiny-skills-v0:25", "noisy"),
            ("tiny-skills-v0:30", "noisy"),
        ],
        annotator="alice",
    )
    with pytest.raises(ValueError, match="must be one of"):
        store.add("tiny-skills-v0:2", "great")
    extractor = SkillExtractor(_config(tmp_path, tiny_dataset, teacher="store", labels=str(tmp_path / "human.db")))
    extractor.train_classifier()
    assert extractor.metrics["labels"] == {"structured": 2, "noisy": 2}
    assert len(TrajectoryLabelStore(tmp_path / "human.db")) == 4  # the trainer added none


def test_the_numpy_decoder_matches_torch():
    from sb3_skip.skills.defaults import default_skills_path
    from sb3_skip.skills.execution import SkillDecoder

    decoder = SkillDecoder(SkillCheckpoint.load(default_skills_path()))
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs, z = rng.normal(size=59).astype(np.float32) * 3, rng.normal(size=10).astype(np.float32)
        decoder.start(z)
        with th.no_grad():
            expected = decoder.model.decoder.act(decoder._state(obs), th.as_tensor(z)[None])[0].numpy()
        np.testing.assert_allclose(decoder.action(obs, 0), expected, atol=1e-5)


def test_a_positions_decoder_does_not_see_the_velocities():
    """With ``decoder_state`` the decoder acts on those entries alone: velocities changed, the same
    action; a joint position changed, another. Torch and the numpy path of SkillDecoder agree."""
    from sb3_skip.skills.execution import SkillDecoder
    from sb3_skip.skills.windows import StateNormalizer

    th.manual_seed(0)
    config = SkillModelConfig(obs_dim=59, action_dim=9, hidden=32, decoder_state=POSITION_OBS_INDICES)
    model = SkillModel(config).eval()
    assert model.decoder.net[0].in_features == 30 + 10
    normalizer = StateNormalizer(mean=np.zeros(59), std=np.ones(59))
    decoder = SkillDecoder(SkillCheckpoint(config=config, model=model, normalizer=normalizer))
    rng = np.random.default_rng(0)
    obs, z = rng.normal(size=59).astype(np.float32), rng.normal(size=10).astype(np.float32)
    moving = obs.copy()
    moving[9:18] += 1.0  # robot joint velocities
    moving[39:59] -= 1.0  # object joint velocities
    displaced = obs.copy()
    displaced[3] += 1.0  # a robot joint position
    decoder.start(z)
    np.testing.assert_array_equal(decoder.action(obs, 0), decoder.action(moving, 0))
    assert np.abs(decoder.action(obs, 0) - decoder.action(displaced, 0)).max() > 1e-3
    with th.no_grad():
        expected = model.decoder.act(th.as_tensor(displaced)[None], th.as_tensor(z)[None])[0].numpy()
    np.testing.assert_allclose(decoder.action(displaced, 0), expected, atol=1e-5)


def test_bad_model_settings_and_decoder_states_are_refused():
    with pytest.raises(ValueError, match="kind must be"):
        SkillModelConfig(obs_dim=59, action_dim=9, kind="skill")
    with pytest.raises(ValueError, match=r"state indices in \[0, 59\)"):
        SkillModelConfig(obs_dim=59, action_dim=9, decoder_state=(0, 59))
    with pytest.raises(ValueError, match="open-loop decoder sees no state"):
        SkillModelConfig(obs_dim=59, action_dim=9, decoder="open_loop", decoder_state=(0, 1))
    with pytest.raises(ValueError, match="--decoder-state"):
        ExtractionConfig(dataset="d", out="o", decoder_state="velocities")


def test_the_posterior_network_is_a_setting(tmp_path, tiny_dataset):
    from sb3_skip.skills.model import MlpPosterior, SkillPosterior

    extractor = SkillExtractor(_config(tmp_path, tiny_dataset))  # the default since 2026-12-17
    assert isinstance(extractor.model.posterior, MlpPosterior) and extractor.model_config.posterior == "mlp"
    lstm = SkillExtractor(_config(tmp_path, tiny_dataset, posterior="lstm"))
    assert isinstance(lstm.model.posterior, SkillPosterior) and lstm.model_config.posterior == "lstm"
    with pytest.raises(ValueError, match="--posterior must be one of"):
        _config(tmp_path, tiny_dataset, posterior="gru")
    with pytest.raises(ValueError, match="posterior must be one of"):
        SkillModelConfig(obs_dim=59, action_dim=9, posterior="gru")
    with pytest.raises(ValueError, match="windows of exactly 10 steps, got 9 states"):
        extractor.model.encode_mean(th.randn(2, 9, 59), th.rand(2, 9, 9))


@pytest.mark.slow
def test_an_mlp_posterior_checkpoint_round_trips_and_older_checkpoints_stay_lstm(tmp_path, tiny_dataset):
    checkpoint = extract_skills(_config(tmp_path, tiny_dataset))
    loaded = SkillCheckpoint.load(tmp_path / "skills.pt")
    assert loaded.config.posterior == "mlp" and loaded.config == checkpoint.config
    window = th.randn(3, 11, 59), th.rand(3, 10, 9)
    th.testing.assert_close(loaded.model.encode_mean(*window), checkpoint.model.encode_mean(*window))
    # A config written before the setting existed has no "posterior": it was, and stays, the LSTM.
    older = {k: v for k, v in checkpoint.config.to_dict().items() if k != "posterior"}
    assert SkillModelConfig(**older).posterior == "lstm"


@pytest.mark.slow
@pytest.mark.parametrize(("decoder_kind", "posterior"), [("closed_loop", "lstm"), ("open_loop", "lstm"), ("closed_loop", "mlp")])
def test_a_decoder_fitted_to_saturated_actions_reproduces_them_when_executed(decoder_kind, posterior):
    """The loss scores the executed action tanh(output): saturated commands (|a| = 0.98, as the
    scripted expert's gripper) come out at 0.98 through SkillDecoder, not at tanh(0.98) = 0.75."""
    from sb3_skip.skills.execution import SkillDecoder
    from sb3_skip.skills.windows import StateNormalizer

    th.manual_seed(0)
    rng = np.random.default_rng(0)
    signs = rng.choice([-1.0, 1.0], size=(8, 1, 9))
    actions = th.as_tensor(np.repeat(0.98 * signs, 10, axis=1), dtype=th.float32)  # (8 windows, H, 9)
    states = th.as_tensor(rng.normal(0, 1, size=(8, 11, 59)), dtype=th.float32)
    states[:, :, 9:18] = th.as_tensor(signs, dtype=th.float32)  # the state says which command is due
    config = SkillModelConfig(obs_dim=59, action_dim=9, hidden=32, decoder=decoder_kind, posterior=posterior)
    model = SkillModel(config)
    optimizer = th.optim.Adam(model.parameters(), lr=3e-3)
    for _ in range(300):
        loss = model.window_loss(model.losses(states, actions)).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    normalizer = StateNormalizer(mean=np.zeros(59), std=np.ones(59))
    decoder = SkillDecoder(SkillCheckpoint(config=model.config, model=model.eval(), normalizer=normalizer))
    executed = []
    for window in range(8):
        decoder.start(model.encode_mean(states[window : window + 1], actions[window : window + 1])[0].numpy())
        executed.append([decoder.action(states[window, k].numpy(), k) for k in range(10)])
    errors = np.abs(np.asarray(executed) - actions.numpy())
    assert np.all(np.sign(executed) == np.sign(actions.numpy()))
    # A loss on the raw output leaves every entry at tanh(0.98) = 0.75, 0.23 off. (The open-loop
    # decoder's first action depends on z alone and is still learning it after 300 steps.)
    assert np.median(errors) < 0.03, f"median executed-action error {np.median(errors):.3f}"
    if decoder_kind == "closed_loop":
        # The MLP posterior (64 wide here, on 680 inputs) separates the 8 windows a little later.
        assert errors.max() < (0.03 if posterior == "lstm" else 0.05), (
            f"executed actions differ from the saturated targets by up to {errors.max():.3f}"
        )


def test_the_cosine_schedule_decays_the_learning_rate_to_zero(tmp_path, tiny_dataset):
    extractor = SkillExtractor(_config(tmp_path, tiny_dataset, weighting="none", steps=100, lr_schedule="cosine"))
    rates = [extractor.learning_rate(s) for s in (0, 50, 100)]
    assert rates[0] == pytest.approx(1e-3) and rates[1] == pytest.approx(5e-4) and rates[2] == pytest.approx(0.0)
    constant = _config(tmp_path / "c", tiny_dataset, weighting="none", lr_schedule="constant")
    assert SkillExtractor(constant).learning_rate(20) == pytest.approx(1e-3)
    with pytest.raises(ValueError, match="lr-schedule"):
        _config(tmp_path, tiny_dataset, lr_schedule="linear")


def test_a_mixture_prior_fits_two_modes_that_one_gaussian_averages():
    """From one state, half the skills lie at +2 and half at -2: one Gaussian centres between the
    modes (where no skill lies), a mixture of two puts a component on each."""
    from sb3_skip.skills.model import MixturePrior, SkillPrior

    th.manual_seed(0)
    config = SkillModelConfig(obs_dim=4, action_dim=2, latent_dim=2, hidden=32, prior_components=2)
    state = th.zeros(256, 4)
    mean_q = th.cat([th.full((128, 2), 2.0), th.full((128, 2), -2.0)])
    log_std_q = th.full((256, 2), np.log(0.1))
    priors = {"gaussian": SkillPrior(config), "mixture": MixturePrior(config)}
    for prior in priors.values():
        optimizer = th.optim.Adam(prior.parameters(), lr=3e-3)
        for _ in range(400):
            z = mean_q + log_std_q.exp() * th.randn_like(mean_q)
            loss = prior.divergence(mean_q, log_std_q, z, state).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    with th.no_grad():
        mean, _ = priors["gaussian"](state[:1])
        log_weight, means, _ = priors["mixture"](state[:1])
    assert mean.abs().max() < 0.5
    assert th.allclose(log_weight.exp(), th.full((1, 2), 0.5), atol=0.1)
    np.testing.assert_allclose(th.sort(means[0, :, 0]).values.numpy(), [-2.0, 2.0], atol=0.2)
    z = mean_q + log_std_q.exp() * th.randn_like(mean_q)
    with th.no_grad():
        kl = {name: float(prior.divergence(mean_q, log_std_q, z, state).mean()) for name, prior in priors.items()}
    # The best mixture is off by log(2) per window (each draw belongs to one of two equal components).
    assert kl["mixture"] < 0.5 < 2.0 < kl["gaussian"]


@pytest.mark.slow
def test_a_mixture_prior_changes_the_prior_alone_and_round_trips(tmp_path, tiny_dataset):
    from sb3_skip.algos.prior_sac.policies import prior_spec_from_checkpoint
    from sb3_skip.skills.execution import SkillDecoder
    from sb3_skip.skills.model import MixturePrior

    gaussian = extract_skills(_config(tmp_path / "one", tiny_dataset, out=str(tmp_path / "one.pt"), prior_components=1))
    mixture = extract_skills(_config(tmp_path / "three", tiny_dataset, out=str(tmp_path / "three.pt"), prior_components=3))
    assert isinstance(mixture.model.prior, MixturePrior) and mixture.config.prior_components == 3
    # The prior is fitted to the detached posterior, from a fork of the RNG: the same seed gives the
    # same posterior and decoder, bit for bit.
    for part in ("posterior", "decoder"):
        ours, theirs = getattr(mixture.model, part).state_dict(), getattr(gaussian.model, part).state_dict()
        assert all(th.equal(ours[k], theirs[k]) for k in theirs)
    assert mixture.prior_divergence is not None and np.isfinite(mixture.prior_divergence)
    loaded = SkillCheckpoint.load(tmp_path / "three.pt")
    assert loaded.config == mixture.config
    z, state = th.randn(4, 10), th.randn(4, 59)
    th.testing.assert_close(loaded.model.prior.log_prob(z, state), mixture.model.prior.log_prob(z, state))
    # Skills drawn from it: seeded, and the deterministic one is the heaviest component's mean.
    decoder, obs = SkillDecoder(loaded), np.zeros(59)
    draws = [decoder.sample_prior(obs, np.random.default_rng(1)) for _ in range(2)]
    np.testing.assert_array_equal(draws[0], draws[1])
    with th.no_grad():
        log_weight, means, _ = loaded.model.prior(loaded.normalizer(th.zeros(1, 59)))
    np.testing.assert_allclose(
        decoder.sample_prior(obs, np.random.default_rng(1), deterministic=True), means[0, log_weight[0].argmax()].numpy()
    )
    assert prior_spec_from_checkpoint(loaded)["components"] == 3
    with pytest.raises(ValueError, match="--prior-components must be an integer >= 1"):
        _config(tmp_path, tiny_dataset, prior_components=0)
    # Older checkpoints have no such entry: they hold one Gaussian.
    older = {k: v for k, v in gaussian.config.to_dict().items() if k != "prior_components"}
    assert SkillModelConfig(**older).prior_components == 1


# ---- refitting the prior on another dataset (sb3-skip refit-prior) -------------------------------------


@pytest.fixture(scope="module")
def other_dataset(tmp_path_factory):
    """Other behaviour than tiny_dataset's: its experts' actions sit 0.4 higher, so their skills differ."""
    rng = np.random.default_rng(1)
    records = [_episode(rng, "expert") for _ in range(20)] + [_episode(rng, "random") for _ in range(20)]
    for record in records[:20]:
        record.actions[:] = np.clip(record.actions + 0.4, -1, 1)
        record.observations[1:, 9:18] = record.actions + rng.normal(0, 0.01, size=record.actions.shape)
    return write_dataset(records, tmp_path_factory.mktemp("data") / "tiny-other-v0")


def _refit_config(tmp_path, skills, dataset, **kwargs):
    from sb3_skip.skills.prior_refit import PriorRefitConfig

    defaults = dict(skills=str(skills), dataset=str(dataset), out=str(tmp_path / "refit.pt"), steps=300, batch_size=32)
    defaults.update(checkpoint_freq=10, log_freq=10, progress=False, **kwargs)
    return PriorRefitConfig(**defaults)


def _divergence_on(checkpoint, dataset, seed=0):
    """Mean KL(q || p) of the checkpoint's prior over windows of a dataset's expert trajectories."""
    from sb3_skip.data.dataset import load_offline_dataset
    from sb3_skip.skills.windows import WindowSampler

    sampler = WindowSampler(load_offline_dataset(dataset).select("expert"), checkpoint.config.horizon)
    states, actions, _ = sampler.sample(256, np.random.default_rng(seed))
    normalized = checkpoint.normalizer(states)
    with th.no_grad():
        mean_q, log_std_q = checkpoint.model.posterior(normalized[:, : checkpoint.config.horizon], actions)
    return float(checkpoint.model.prior_divergence(mean_q, log_std_q, normalized[:, 0]).mean())


@pytest.mark.slow
def test_a_refitted_prior_fits_the_new_data_and_keeps_the_skills(tmp_path, tiny_dataset, other_dataset):
    from sb3_skip.skills.prior_refit import refit_prior

    base_path = tmp_path / "base.pt"
    extract_skills(_config(tmp_path, tiny_dataset, out=str(base_path), steps=200, prior_components=3))
    base = SkillCheckpoint.load(base_path)
    refitted = refit_prior(_refit_config(tmp_path, base_path, other_dataset))
    loaded = SkillCheckpoint.load(tmp_path / "refit.pt")
    # The skills are the base's, tensor for tensor; the prior is new and of the same kind.
    ours, theirs = loaded.model.state_dict(), base.model.state_dict()
    assert all(th.equal(ours[k], theirs[k]) for k in theirs if not k.startswith("prior."))
    assert not all(th.equal(ours[k], theirs[k]) for k in theirs if k.startswith("prior."))
    assert loaded.config == base.config and np.array_equal(loaded.latent_scale, base.latent_scale)
    assert all(th.equal(a, b) for a, b in zip(loaded.classifier.state_dict().values(), base.classifier.state_dict().values()))
    # The new prior explains the new data's skills better than the base prior does, and the old
    # data's worse: it learned from the other dataset.
    assert _divergence_on(loaded, other_dataset) < 0.8 * _divergence_on(base, other_dataset)
    assert _divergence_on(loaded, tiny_dataset) > _divergence_on(base, tiny_dataset)
    refit = loaded.info["prior_refit"]
    assert refit["episodes"] == 40 and refit["classifier_accuracy"] > 0.9 and not refit["resumed"]
    assert refitted.prior_divergence == loaded.prior_divergence != base.prior_divergence


@pytest.mark.slow
def test_an_interrupted_prior_refit_resumes_to_the_same_prior(tmp_path, tiny_dataset, other_dataset, monkeypatch):
    from sb3_skip.skills.prior_refit import PriorRefitter, refit_prior

    base_path = tmp_path / "base.pt"
    extract_skills(_config(tmp_path, tiny_dataset, out=str(base_path), steps=20))
    whole = refit_prior(_refit_config(tmp_path / "whole", base_path, other_dataset, steps=40))
    crashing = PriorRefitter(_refit_config(tmp_path, base_path, other_dataset, steps=40))
    original = crashing.train_step

    def crash_at_step_25(*batch):
        if crashing.step == 25:
            raise KeyboardInterrupt
        return original(*batch)

    monkeypatch.setattr(crashing, "train_step", crash_at_step_25)
    with pytest.raises(KeyboardInterrupt):
        crashing.run()
    assert not (tmp_path / "refit.pt").exists()  # no checkpoint from a crashed run
    resumed = refit_prior(_refit_config(tmp_path, base_path, other_dataset, steps=40))
    assert resumed.info["prior_refit"]["resumed"]
    ours, theirs = resumed.model.prior.state_dict(), whole.model.prior.state_dict()
    assert all(th.equal(ours[k], theirs[k]) for k in theirs)  # the same prior as the run never interrupted
    with pytest.raises(ValueError, match="other settings"):
        PriorRefitter(_refit_config(tmp_path, base_path, other_dataset, steps=40, seed=1)).try_resume()
    (tmp_path / "refit.pt.run" / "prior-refit" / "state.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="not a readable prior-refit state.*delete"):
        PriorRefitter(_refit_config(tmp_path, base_path, other_dataset, steps=40)).try_resume()


def test_bad_prior_refits_are_refused_with_what_to_do(tmp_path, tiny_dataset, capsys):
    from sb3_skip.cli.main import main
    from sb3_skip.skills.prior_refit import PriorRefitter

    flat_path = tmp_path / "flat.pt"
    extract_skills(_config(tmp_path, tiny_dataset, out=str(flat_path), steps=2, kind="flat"))
    with pytest.raises(ValueError, match="flat behaviour prior"):
        PriorRefitter(_refit_config(tmp_path, flat_path, tiny_dataset))
    with pytest.raises(ValueError, match="is the checkpoint being refitted"):
        _refit_config(tmp_path, flat_path, tiny_dataset, out=str(flat_path))
    with pytest.raises(ValueError, match="--steps must be >= 1"):
        _refit_config(tmp_path, flat_path, tiny_dataset, steps=0)
    code = main(["refit-prior", "--skills", str(tmp_path / "missing.pt"), "--dataset", str(tiny_dataset), "--out", "x.pt"])
    assert code == 2 and "No skill checkpoint" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_refit_prior(tmp_path, tiny_dataset, other_dataset, capsys):
    from sb3_skip.cli.main import main

    base_path = tmp_path / "base.pt"
    extract_skills(_config(tmp_path, tiny_dataset, out=str(base_path), steps=5))
    out = tmp_path / "refit.pt"
    argv = ["refit-prior", "--skills", str(base_path), "--dataset", str(other_dataset), "--out", str(out), "--steps", "5"]
    assert main([*argv, "--batch-size", "16"]) == 0
    assert "the prior refitted on 40 trajectories" in capsys.readouterr().out
    assert SkillCheckpoint.load(out).info["prior_refit"]["batch_size"] == 16
    assert (tmp_path / "refit.pt.run" / "prior-refit" / "logs" / "progress.csv").is_file()


@pytest.mark.slow
def test_extract_with_a_prior_dataset_is_extract_then_refit_prior(tmp_path, tiny_dataset, other_dataset):
    from sb3_skip.skills.prior_refit import refit_prior

    plain = extract_skills(_config(tmp_path, tiny_dataset, out=str(tmp_path / "plain.pt"), steps=40, prior_components=3))
    both = extract_skills(
        _config(
            tmp_path, tiny_dataset, out=str(tmp_path / "both.pt"), steps=40, prior_components=3, prior_dataset=str(other_dataset)
        )
    )
    # The skills train the same without the prior term (the prior sees the posterior detached) ...
    ours, theirs = both.model.state_dict(), plain.model.state_dict()
    assert all(th.equal(ours[k], theirs[k]) for k in theirs if not k.startswith("prior."))
    assert not all(th.equal(ours[k], theirs[k]) for k in theirs if k.startswith("prior."))
    # ... and the prior is the one refit-prior fits to the plain extraction's checkpoint, tensor for tensor.
    refitted = refit_prior(_refit_config(tmp_path, tmp_path / "plain.pt", other_dataset, steps=40))
    loaded = SkillCheckpoint.load(tmp_path / "both.pt")
    theirs = refitted.model.state_dict()
    assert all(th.equal(v, theirs[k]) for k, v in loaded.model.state_dict().items())
    assert loaded.info["extraction"]["prior_dataset"] == str(other_dataset)
    assert loaded.info["prior_refit"]["skills"] is None and loaded.prior_divergence == refitted.prior_divergence
    with pytest.raises(ValueError, match="--prior-dataset refits a skill prior"):
        _config(tmp_path, tiny_dataset, kind="flat", prior_dataset=str(other_dataset))
