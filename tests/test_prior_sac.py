"""Prior-regularised SAC: divergence, actor initialised from the prior, warm-up, save / load."""

import dataclasses

import numpy as np
import pytest
import torch as th
from test_skill_env import FakeKitchen

from sb3_skip.algos import PriorSAC
from sb3_skip.skills import SkillCheckpoint, SkillModelConfig, StateNormalizer, build_model
from sb3_skip.skills.model import gaussian_kl
from sb3_skip.wrappers import SkillEnv


@pytest.fixture(scope="module")
def skills():
    th.manual_seed(0)
    config = SkillModelConfig(obs_dim=59, action_dim=9)
    model = build_model(config).eval()
    return SkillCheckpoint(config, model, StateNormalizer(mean=np.zeros(59), std=np.ones(59)), latent_scale=np.full(10, 2.0))


def _model(skills, **kwargs):
    env = SkillEnv(FakeKitchen(episode_steps=60), skills)
    defaults = dict(learning_starts=20, batch_size=16, buffer_size=500, seed=0, policy_kwargs=dict(net_arch=[32, 32]))
    defaults.update(kwargs)
    return PriorSAC("PriorSACPolicy", env, skills=skills, **defaults)


def _moved_away_from_the_prior(model):
    """The actor starts as a copy of the prior; perturb it so the divergence is not 0."""
    with th.no_grad():
        for p in model.policy.actor.body.parameters():
            p.add_(0.05 * th.randn_like(p))
    return model


def test_the_divergence_is_the_analytic_kl_of_two_gaussians(skills):
    model = _moved_away_from_the_prior(_model(skills))
    obs = th.randn(64, 59)
    with th.no_grad():
        mean_pi, log_std_pi, _ = model.policy.actor.get_action_dist_params(obs)
        mean_p, log_std_p = model.policy.prior(obs)
        expected = th.distributions.kl_divergence(
            th.distributions.Normal(mean_pi, log_std_pi.exp()), th.distributions.Normal(mean_p, log_std_p.exp())
        ).sum(-1)
        got = model.policy.divergence(obs, kl_cap=1e9, prior_std_floor=1e-6)
    th.testing.assert_close(got, expected, rtol=1e-4, atol=1e-5)
    capped = model.policy.divergence(obs, kl_cap=0.01, prior_std_floor=1e-6)
    assert capped.max() <= 0.01


def test_the_update_s_batched_prior_pass_gives_the_same_divergence(skills):
    # train() runs the prior once on cat(s, s') and hands each half to act_and_diverge.
    model = _moved_away_from_the_prior(_model(skills))
    obs = th.randn(32, 59)
    with th.no_grad():
        both = model.policy.prior(th.cat([obs, -obs]))
        th.manual_seed(1)
        _, alone = model.act_and_diverge(-obs)
        th.manual_seed(1)
        _, batched = model.act_and_diverge(-obs, (both[0][32:], both[1][32:]))
    assert alone.abs().max() > 0.01  # the actor really differs from the prior
    th.testing.assert_close(batched, alone)


def test_the_actor_starts_as_the_prior(skills):
    model = _model(skills)
    obs = th.randn(16, 59)
    with th.no_grad():
        assert model.policy.divergence(obs, 50.0, 1e-6).abs().max() < 1e-6
        mean_pi, _, _ = model.policy.actor.get_action_dist_params(obs)
        mean_z, _ = skills.model.prior(skills.normalizer(obs))
    th.testing.assert_close(mean_pi * 2.0, mean_z)  # divided by the latent scale 2


def test_prior_sac_learns_and_round_trips_through_save_load(skills, tmp_path):
    model = _model(skills, target_divergence=1.0)
    model.learn(total_timesteps=60)
    assert model.replay_buffer.pos == 60
    assert model.logger.name_to_value.get("train/divergence") is not None or model._n_updates > 0
    obs = np.random.default_rng(0).normal(size=(5, 59))
    before = model.predict(obs, deterministic=True)[0]
    model.save(tmp_path / "prior_sac.zip")
    loaded = PriorSAC.load(tmp_path / "prior_sac.zip")
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], before, rtol=1e-6, atol=1e-6)
    th.testing.assert_close(loaded.log_alpha, model.log_alpha)
    for a, b in zip(loaded.policy.prior.parameters(), model.policy.prior.parameters()):
        th.testing.assert_close(a, b)
    assert not any(p.requires_grad for p in loaded.policy.prior.parameters())


def test_a_buffer_larger_than_the_run_changes_nothing_but_memory(skills):
    # sac.yml sizes its buffer to the default budget (n_timesteps): every run within it trains as with a
    # larger one, since SB3 samples only the filled rows.
    trained = []
    for size in (100, 5000):
        model = _model(skills, buffer_size=size)
        model.learn(total_timesteps=80)
        assert model.replay_buffer.pos == 80 and not model.replay_buffer.full
        trained.append(model)
    for a, b in zip(trained[0].policy.parameters(), trained[1].policy.parameters()):
        th.testing.assert_close(a, b, rtol=0, atol=0)
    th.testing.assert_close(trained[0].log_alpha, trained[1].log_alpha, rtol=0, atol=0)


def test_alpha_rises_when_the_policy_strays_from_the_prior(skills):
    model = _model(skills, target_divergence=0.0, learning_starts=10)
    model.learn(total_timesteps=40)
    assert model.log_alpha.item() > 0.0  # started at log(1) = 0; divergence > target raises alpha


def test_alpha_max_holds_the_tuned_alpha_below_its_ceiling_and_round_trips(skills, tmp_path):
    # The divergence stays above a target of 0, so the tuning raises alpha at every step.
    free = _model(skills, target_divergence=0.0, learning_starts=10, alpha_init=0.1)
    free.learn(total_timesteps=40)
    capped = _model(skills, target_divergence=0.0, learning_starts=10, alpha_init=0.1, alpha_max=0.1002)
    capped.learn(total_timesteps=40)
    assert th.exp(free.log_alpha).item() > 0.1002
    assert th.exp(capped.log_alpha).item() == pytest.approx(0.1002)
    assert th.exp(_model(skills, alpha_max=0.5).log_alpha).item() == pytest.approx(0.5)  # from alpha_init 1
    capped.save(tmp_path / "capped.zip")
    assert PriorSAC.load(tmp_path / "capped.zip").alpha_max == 0.1002


@pytest.mark.parametrize("alpha_max", [0.0, -1.0, "0.5", True])
def test_an_alpha_max_that_is_not_a_positive_number_is_refused(skills, alpha_max):
    with pytest.raises(ValueError, match="the ceiling on alpha is a number > 0"):
        _model(skills, alpha_max=alpha_max)


def _mean_critic_value(model, n: int = 60) -> float:
    """Mean over the buffer's first ``n`` transitions of the smaller critic's Q(s, a)."""
    obs = th.as_tensor(model.replay_buffer.observations[:n, 0], dtype=th.float32)
    actions = th.as_tensor(model.replay_buffer.actions[:n, 0], dtype=th.float32)
    with th.no_grad():
        return float(th.min(th.cat(model.critic(obs, actions), dim=1), dim=1).values.mean())


def _critic_after_idle_updates(skills, divergence_in_target: bool) -> float:
    """Mean Q over the buffer after critic updates on transitions that earn 0 and never end."""
    model = _model(
        skills,
        learning_starts=1000,
        gamma=0.9,
        tau=1.0,
        alpha_init=10.0,
        learn_alpha=False,
        learning_rate=3e-3,
        divergence_in_target=divergence_in_target,
    )
    model.learn(total_timesteps=60)  # fills the buffer; no update before learning_starts
    for _ in range(4):
        _moved_away_from_the_prior(model)
    model.replay_buffer.rewards[:] = 0.0
    model.replay_buffer.dones[:] = 0.0
    model.train(gradient_steps=1000, batch_size=32)
    return _mean_critic_value(model)


def test_the_divergence_can_be_left_out_of_the_critic_s_target(skills, tmp_path):
    # With the term the critic learns the discounted divergence ahead, -alpha D / (1 - gamma) (alpha 10,
    # gamma 0.9: -100 D); without it, the value of a reward of 0. The actor's loss keeps alpha D either way.
    with_term, without = _critic_after_idle_updates(skills, True), _critic_after_idle_updates(skills, False)
    assert with_term < -0.5 and abs(without) < 0.1 * abs(with_term)
    model = _model(skills, divergence_in_target=False)
    model.save(tmp_path / "no_term.zip")
    assert PriorSAC.load(tmp_path / "no_term.zip").divergence_in_target is False
    assert _model(skills).divergence_in_target is True  # SPiRL's target by default
    with pytest.raises(ValueError, match="True or False"):
        _model(skills, divergence_in_target="no")


def test_a_time_limit_is_stored_as_a_terminal_when_asked(skills, tmp_path):
    # FakeKitchen(60 env steps) under the skill env: every 6th skill transition is a truncation.
    for as_terminals, sampled_done in ((True, 1.0), (False, 0.0)):
        model = _model(skills, learning_starts=1000, time_limits_as_terminals=as_terminals)
        model.learn(total_timesteps=60)
        last = np.arange(5, 60, 6)  # the truncated transitions
        assert model.replay_buffer.dones[last, 0].tolist() == [1.0] * len(last)
        assert model.replay_buffer.dones[:60, 0].sum() == len(last)
        batch = model.replay_buffer._get_samples(last)
        assert batch.dones.flatten().tolist() == [sampled_done] * len(last)
    model.save(tmp_path / "terminals.zip")
    assert PriorSAC.load(tmp_path / "terminals.zip").replay_buffer_kwargs["handle_timeout_termination"] is True
    model = _model(skills, time_limits_as_terminals=True)
    model.save(tmp_path / "terminals.zip")
    loaded = PriorSAC.load(tmp_path / "terminals.zip")
    assert loaded.time_limits_as_terminals is True and loaded.replay_buffer_kwargs["handle_timeout_termination"] is False
    with pytest.raises(ValueError, match="contradicts"):
        _model(skills, time_limits_as_terminals=True, replay_buffer_kwargs=dict(handle_timeout_termination=True))
    with pytest.raises(ValueError, match="True or False"):
        _model(skills, time_limits_as_terminals=1)


def _critic_of_costly_steps(skills, time_limits_as_terminals: bool) -> float:
    """Mean Q over a buffer of episodes of 6 skills that each cost 1, after critic updates."""
    model = _model(
        skills,
        learning_starts=1000,
        gamma=0.9,
        tau=1.0,
        learn_alpha=False,
        learning_rate=3e-3,
        divergence_in_target=False,
        time_limits_as_terminals=time_limits_as_terminals,
    )
    model.learn(total_timesteps=60)
    model.replay_buffer.rewards[:] = -1.0
    model.train(gradient_steps=1000, batch_size=32)
    return _mean_critic_value(model)


def test_with_terminal_time_limits_the_critic_is_bounded_by_the_skills_left(skills):
    # Bootstrapped through the limit, a cost of 1 per skill is worth -1 / (1 - gamma) = -10 everywhere;
    # stored as terminals, at most the 6 skills left in an episode: about -3 on average over its steps.
    bounded, bootstrapped = _critic_of_costly_steps(skills, True), _critic_of_costly_steps(skills, False)
    assert -5.5 < bounded < -2.0
    assert bootstrapped < -7.0


def test_an_auto_target_divergence_is_the_checkpoint_s_measured_one_and_is_saved(skills, tmp_path):
    measured = dataclasses.replace(skills, prior_divergence=7.5)
    model = _model(measured, target_divergence="auto")
    assert model.target_divergence == 7.5
    model.save(tmp_path / "auto.zip")
    assert PriorSAC.load(tmp_path / "auto.zip").target_divergence == 7.5  # a number once resolved


@pytest.mark.parametrize(
    ("target", "match"), [("auto", "lacks"), ("big", "a number of nats or 'auto'"), (-1.0, ">= 0"), (float("nan"), ">= 0")]
)
def test_a_target_divergence_that_cannot_be_used_is_refused(skills, target, match):
    assert skills.prior_divergence is None  # as in checkpoints extracted before it was measured
    with pytest.raises(ValueError, match=match):
        _model(skills, target_divergence=target)


def test_a_prior_std_scale_widens_the_prior_the_actor_and_the_warm_up_and_is_saved(skills, tmp_path):
    obs = th.randn(256, 59)
    plain, wide = _model(skills), _model(skills, prior_std_scale=np.float32(2.0))  # numpy numbers are numbers too
    with th.no_grad():
        (mean_1, log_std_1), (mean_2, log_std_2) = plain.policy.prior(obs), wide.policy.prior(obs)
        th.testing.assert_close(mean_2, mean_1)
        th.testing.assert_close(log_std_2 - log_std_1, th.full_like(log_std_1, np.log(2.0)))
        # The actor starts as a copy of the widened prior, so the divergence starts at 0 again.
        assert wide.policy.divergence(obs, 50.0, 1e-6).abs().max() < 1e-5
        th.manual_seed(0)
        spread_1 = th.atanh(plain.policy.sample_prior(obs.repeat(8, 1)).clamp(-0.999, 0.999)) - mean_1.repeat(8, 1)
        th.manual_seed(0)
        spread_2 = th.atanh(wide.policy.sample_prior(obs.repeat(8, 1)).clamp(-0.999, 0.999)) - mean_2.repeat(8, 1)
    assert spread_2.std() > 1.8 * spread_1.std()  # the warm-up's skills are drawn twice as wide
    wide.save(tmp_path / "wide.zip")
    loaded = PriorSAC.load(tmp_path / "wide.zip")
    with th.no_grad():
        th.testing.assert_close(loaded.policy.prior(obs)[1], log_std_2)


def test_a_prior_spec_saved_before_the_std_scale_existed_means_the_prior_as_learned(skills):
    from sb3_skip.algos.prior_sac.policies import PriorNetwork, prior_spec_from_checkpoint

    spec = prior_spec_from_checkpoint(skills)
    old = {k: v for k, v in spec.items() if k != "std_scale"}  # the spec of a model saved before
    new, legacy = PriorNetwork(spec), PriorNetwork(old)
    legacy.load_state_dict(new.state_dict())
    obs = th.randn(8, 59)
    with th.no_grad():
        th.testing.assert_close(legacy(obs), new(obs))


@pytest.mark.parametrize("scale", [0.0, -1.0, float("nan"), float("inf"), "wide", True])
def test_a_prior_std_scale_that_is_not_a_positive_number_is_refused(skills, scale):
    with pytest.raises(ValueError, match="prior_std_scale"):
        _model(skills, prior_std_scale=scale)


def test_a_flat_behaviour_prior_regularises_sac_in_the_atomic_action_space():
    th.manual_seed(0)
    config = SkillModelConfig(obs_dim=59, action_dim=9, kind="flat")
    flat = SkillCheckpoint(config, build_model(config).eval(), StateNormalizer(mean=np.zeros(59), std=np.ones(59)))
    model = PriorSAC(
        "PriorSACPolicy",
        FakeKitchen(episode_steps=30),
        skills=flat,
        learning_starts=20,
        batch_size=16,
        buffer_size=200,
        seed=0,
        policy_kwargs=dict(net_arch=[32, 32]),
        target_divergence=1.0,
    )
    assert model.action_space.shape == (9,)
    obs = th.randn(8, 59)
    with th.no_grad():
        assert model.policy.divergence(obs, 50.0, 1e-6).abs().max() < 1e-6  # the actor starts as the prior
        mean_prior, _ = flat.model(obs)
        mean_actor, _, _ = model.policy.actor.get_action_dist_params(obs)
    th.testing.assert_close(mean_actor, mean_prior)  # scale 1: pre-tanh actions
    model.learn(total_timesteps=40)
    assert model._n_updates > 0


def test_the_zoo_s_search_space_samples_arguments_that_build_a_prior_sac(skills):
    from optuna.trial import FixedTrial
    from rl_zoo3 import hyperparams_opt

    from sb3_skip.zoo.train import register_zoo_algorithms

    register_zoo_algorithms()
    chosen = dict(learning_rate=1e-4, batch_size=128, gamma=0.99, tau=0.01, target_divergence=2.0, prior_std_scale=1.5)
    params = hyperparams_opt.HYPERPARAMS_SAMPLER["sac"](FixedTrial(chosen), 10, 1, {})
    assert params == chosen
    model = _model(skills, **{k: v for k, v in params.items() if k != "batch_size"})
    assert model.policy.prior_spec["std_scale"] == 1.5 and model.target_divergence == 2.0


@pytest.fixture(scope="module")
def mixture_skills():
    th.manual_seed(0)
    config = SkillModelConfig(obs_dim=59, action_dim=9, prior_components=3)
    model = build_model(config).eval()
    return SkillCheckpoint(config, model, StateNormalizer(mean=np.zeros(59), std=np.ones(59)), latent_scale=np.full(10, 2.0))


def test_the_divergence_to_a_mixture_of_equal_components_estimates_the_gaussian_kl(mixture_skills):
    # D = -H(pi) - log p(u) at u ~ pi: averaged over draws, a mixture of three copies of one
    # Gaussian must give that Gaussian's analytic KL.
    model = _moved_away_from_the_prior(_model(mixture_skills))
    obs = th.randn(1, 59).expand(20_000, -1)
    with th.no_grad():
        mean_pi, log_std_pi, _ = model.policy.actor.get_action_dist_params(obs)
        _, means, log_stds = model.policy.prior(obs)
        copies = (th.full((20_000, 3), -np.log(3.0)), means[:, :1].expand(-1, 3, -1), log_stds[:, :1].expand(-1, 3, -1))
        one = model.policy.divergence_between(mean_pi, log_std_pi, (means[:, 0], log_stds[:, 0]), 1e9, 1e-6)
        draws = mean_pi + log_std_pi.exp() * th.randn_like(mean_pi)
        estimate = model.policy.divergence_between(mean_pi, log_std_pi, copies, 1e9, 1e-6, draws)
    assert one[0] > 1.0  # far enough from 0 to mean something
    assert abs(float(estimate.mean() - one[0])) < 0.03 * float(one[0])
    with pytest.raises(ValueError, match="pass gaussian_actions"):
        model.policy.divergence_between(mean_pi, log_std_pi, copies, 1e9, 1e-6)


def test_a_mixture_prior_s_actor_is_fitted_to_it_before_rl_and_round_trips(mixture_skills, tmp_path):
    model = _model(mixture_skills, target_divergence=1.0, prior_fit_steps=500)
    # The actor (one Gaussian) starts from the prior's hidden layers, not its mixture output layer.
    prior_layers, actor_layers = model.policy.prior.net.state_dict(), model.policy.actor.body.net.state_dict()
    last = f"{len(model.policy.prior.net) - 1}."
    assert all(th.equal(actor_layers[k], v) for k, v in prior_layers.items() if not k.startswith(last))
    assert actor_layers[f"{last}weight"].shape[0] == 20 and prior_layers[f"{last}weight"].shape[0] == 3 * 21
    obs = th.randn(256, 59)

    def distance_to_the_moments():
        mean, log_std, _ = model.policy.actor.get_action_dist_params(obs)
        return gaussian_kl(*model.policy.prior_moments(obs), mean, log_std).sum(-1).mean()

    with th.no_grad():
        before = distance_to_the_moments()
        warm_up = model.policy.sample_prior(obs)
    assert warm_up.shape == (256, 10) and warm_up.abs().max() <= 1
    model.learn(total_timesteps=60)
    assert model._actor_fitted
    with th.no_grad():
        after = distance_to_the_moments()
    assert after < 0.5 * before
    model.save(tmp_path / "mixture.zip")
    loaded = PriorSAC.load(tmp_path / "mixture.zip")
    assert loaded._actor_fitted and loaded.policy.prior.components == 3  # a resumed run does not fit again
    sample = np.random.default_rng(0).normal(size=(5, 59))
    np.testing.assert_allclose(
        loaded.predict(sample, deterministic=True)[0], model.predict(sample, deterministic=True)[0], atol=1e-6
    )
    with pytest.raises(ValueError, match="prior_fit_steps"):
        _model(mixture_skills, prior_fit_steps=-1)


def test_a_mixture_s_moments_are_its_mean_and_variance(mixture_skills):
    model = _model(mixture_skills)
    obs = th.randn(4, 59)
    with th.no_grad():
        log_weight, means, log_stds = model.policy.prior(obs)
        mean, log_std = model.policy.prior_moments(obs)
        pick = th.multinomial(log_weight.exp(), 200_000, replacement=True)
        rows = th.arange(4)[:, None]
        draws = means[rows, pick] + log_stds[rows, pick].exp() * th.randn(4, 200_000, 10)
    th.testing.assert_close(mean, draws.mean(dim=1), atol=0.02, rtol=0)
    th.testing.assert_close(log_std.exp(), draws.std(dim=1), atol=0.02, rtol=0.02)
