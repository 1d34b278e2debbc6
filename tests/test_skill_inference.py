"""Refined posterior means: better z for each window, inside the skill box, the model untouched."""

import numpy as np
import pytest
import torch as th

from sb3_skip.skills.inference import refined_posterior_means
from sb3_skip.skills.model import SkillModel, SkillModelConfig


def _model_and_windows(decoder: str = "closed_loop"):
    th.manual_seed(0)
    model = SkillModel(SkillModelConfig(obs_dim=6, action_dim=3, horizon=5, latent_dim=4, hidden=16, decoder=decoder))
    states = th.randn(8, 6, 6)
    actions = th.tanh(2 * th.randn(8, 5, 3))
    return model, states, actions


def _executed_error(model: SkillModel, states: th.Tensor, actions: th.Tensor, z: th.Tensor) -> th.Tensor:
    with th.no_grad():
        return ((th.tanh(model.decoder(states[:, :5], z)) - actions) ** 2).mean(dim=(1, 2))


def test_refinement_lowers_every_windows_error_and_leaves_the_model_as_it_was():
    model, states, actions = _model_and_windows()
    before = {k: v.clone() for k, v in model.state_dict().items()}
    network = refined_posterior_means(model, states, actions, steps=0)
    assert th.equal(network, model.encode_mean(states, actions))
    # The network's means stay as they are at 0 steps, whatever the box: the benchmark's default.
    assert th.equal(network, refined_posterior_means(model, states, actions, steps=0, bound=np.full(4, 1e-3)))
    refined = refined_posterior_means(model, states, actions, steps=50)
    assert (_executed_error(model, states, actions, refined) < _executed_error(model, states, actions, network)).all()
    assert all(th.equal(before[k], v) for k, v in model.state_dict().items())
    assert all(p.requires_grad for p in model.parameters())  # training can go on afterwards


def test_refined_skills_stay_in_the_skill_box():
    model, states, actions = _model_and_windows()
    bound = np.full(4, 0.05, dtype=np.float32)
    z = refined_posterior_means(model, states, actions, steps=50, bound=bound)
    assert z.abs().max() <= 0.05 + 1e-7 and (z.abs() > 0.05 - 1e-6).any()  # the box binds, and holds


def test_sampled_and_pulled_refinements():
    model, states, actions = _model_and_windows()
    with th.no_grad():  # a trained posterior's spread is small (the default's: std ~0.02)
        model.posterior.head.bias[4:] = -4.0
    network = refined_posterior_means(model, states, actions, steps=0)
    sampled = refined_posterior_means(model, states, actions, steps=50, samples=4)
    assert th.equal(sampled, refined_posterior_means(model, states, actions, steps=50, samples=4))  # fixed draws
    assert (_executed_error(model, states, actions, sampled) < _executed_error(model, states, actions, network)).all()
    free = refined_posterior_means(model, states, actions, steps=50)
    held = refined_posterior_means(model, states, actions, steps=50, pull=10.0)
    assert (held - network).norm(dim=1).mean() < 0.5 * (free - network).norm(dim=1).mean()


def test_refinement_needs_a_closed_loop_decoder_and_a_step_count():
    model, states, actions = _model_and_windows("open_loop")
    with pytest.raises(ValueError, match="closed-loop decoder"):
        refined_posterior_means(model, states, actions, steps=5)
    model, states, actions = _model_and_windows()
    for bad in ({"steps": -1}, {"steps": 5, "samples": -1}, {"steps": 5, "pull": -1.0}):
        with pytest.raises(ValueError, match="must be >= 0"):
            refined_posterior_means(model, states, actions, **bad)
