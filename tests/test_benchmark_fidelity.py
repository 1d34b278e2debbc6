"""Skill fidelity measurements: a perfect replay scores perfectly, a useless one does not."""

import numpy as np
import pytest

from sb3_skip.benchmark import fidelity
from sb3_skip.envs.kitchen import SUBTASKS, KitchenTaskEnv

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


class ReplayDecoder:
    """Stands in for SkillDecoder: "skill" z is a window's start step, executed as the demo's own actions."""

    horizon = 10

    def __init__(self, demo, zero: bool = False):
        self.demo, self.zero = demo, zero

    def start(self, z):
        self.first = int(z[0])

    def action(self, obs, step):
        return np.zeros(9, dtype=np.float32) if self.zero else self.demo.actions[self.first + step]


@pytest.fixture(scope="module")
def env_and_demo():
    env = KitchenTaskEnv(SUBTASKS)
    (demo,) = fidelity.fresh_demonstrations(env, "light switch", 1)
    return env, demo


@pytest.fixture()
def window_starts_as_skills(monkeypatch):
    monkeypatch.setattr(
        fidelity, "posterior_means", lambda decoder, demo, starts, refine_steps=0: np.asarray(starts, float)[:, None]
    )


def test_replaying_the_demonstration_itself_is_faithful(env_and_demo, window_starts_as_skills):
    env, demo = env_and_demo
    assert "light switch" in demo.subtasks_completed and len(demo.actions) % 10 != 0  # the end-aligned window is used
    decoder = ReplayDecoder(demo)
    assert fidelity.posterior_replay(env, decoder, demo, "light switch")
    ee, grip = fidelity.one_skill_errors(env, decoder, demo)
    assert len(ee) == len(demo.actions) // 10 == len(grip)
    # metres: the same actions from the same restored state; the env builds its servo targets from
    # noisy joint observations whose draws differ from the demonstration's, so up to a few mm
    assert ee.max() < 5e-3 and grip.max() < 1e-3


def test_replaying_chosen_skills_needs_one_per_window(env_and_demo):
    env, demo = env_and_demo
    starts = fidelity.replay_windows(demo, 10)
    decoder = ReplayDecoder(demo)
    assert fidelity.replay_skills(env, decoder, demo, "light switch", np.asarray(starts, float)[:, None])
    with pytest.raises(ValueError, match="skills for the"):
        fidelity.replay_skills(env, decoder, demo, "light switch", np.zeros((len(starts) - 1, 1)))


def test_a_decoder_that_does_nothing_is_caught(env_and_demo, window_starts_as_skills):
    env, demo = env_and_demo
    decoder = ReplayDecoder(demo, zero=True)
    assert not fidelity.posterior_replay(env, decoder, demo, "light switch")
    ee, _ = fidelity.one_skill_errors(env, decoder, demo)
    assert np.median(ee) > 0.01  # the demonstration's hand moves more than 1 cm in most windows


@pytest.mark.slow
def test_fidelity_of_a_real_checkpoint_and_prior_rollouts(tmp_path, env_and_demo):
    from sb3_skip.data.dataset import write_dataset
    from sb3_skip.skills import ExtractionConfig, extract_skills
    from sb3_skip.skills.execution import SkillDecoder

    env, demo = env_and_demo
    dataset = write_dataset([demo, demo], tmp_path / "tiny-fidelity-v0")
    checkpoint = extract_skills(
        ExtractionConfig(
            dataset=str(dataset), out=str(tmp_path / "s.pt"), weighting="none", steps=2, batch_size=4, progress=False
        )
    )
    decoder = SkillDecoder(checkpoint)
    result = fidelity.subtask_fidelity(decoder, "light switch", [demo], env)
    refined = fidelity.subtask_fidelity(decoder, "light switch", [demo], env, refine_steps=20)
    assert not np.array_equal(refined.ee_error, result.ee_error)  # other skills were executed
    summary = result.summary()
    assert summary["demonstrations"] == 1 and summary["windows"] == len(demo.actions) // 10
    assert 0 <= summary["ee_error_cm_median"] <= summary["ee_error_cm_p90"]
    low, high = summary["ee_error_cm_median_interval"]
    assert low == pytest.approx(summary["ee_error_cm_median"]) == pytest.approx(high)  # one demonstration
    rollouts = fidelity.prior_task_rollouts(decoder, "mk", episodes=2, max_steps=20)
    assert rollouts["episodes"] == 2 and rollouts["episode_steps"] == 20
    assert set(rollouts["episodes_completing_each_subtask"]) == {"microwave", "kettle"}
    assert rollouts == fidelity.prior_task_rollouts(decoder, "mk", episodes=2, max_steps=20)  # seeded
    with pytest.raises(ValueError, match="Unknown task"):
        fidelity.prior_task_rollouts(decoder, "zz", episodes=1)


def test_fidelity_seeds_must_not_be_training_seeds():
    seeds = fidelity.fidelity_seeds("kettle", 20)
    assert len(set(seeds)) == 80 and not set(seeds) & set(fidelity.fidelity_seeds("microwave", 20))
    fidelity.check_seeds_unused(seeds, [1, 2, 3])
    with pytest.raises(ValueError, match="in the training dataset"):
        fidelity.check_seeds_unused(seeds, [seeds[3]])


def test_skipped_demonstrations_are_the_next_ones_not_the_same(env_and_demo):
    env, demo = env_and_demo
    first_two = fidelity.fresh_demonstrations(env, "light switch", 2)
    (second,) = fidelity.fresh_demonstrations(env, "light switch", 1, skip=1)
    assert int(first_two[0].seed) == int(demo.seed) != int(second.seed) == int(first_two[1].seed)
    assert np.array_equal(second.actions, first_two[1].actions)
    with pytest.raises(ValueError, match="skip must be >= 0"):
        fidelity.fresh_demonstrations(env, "light switch", 1, skip=-1)


def test_the_noise_floor_is_the_action_noise_alone(env_and_demo):
    from sb3_skip.experts import rollout_expert

    env, demo = env_and_demo
    seed = fidelity.fidelity_seeds("light switch", 1)[0]
    same, clean = rollout_expert(env, ["light switch"], int(demo.seed), action_noise=0.05, return_clean_actions=True)
    # The clean actions come with the very episode the benchmark replays; they differ by the noise.
    assert int(demo.seed) == seed and np.array_equal(same.actions, demo.actions) and clean.shape == demo.actions.shape
    assert 0.02 < np.abs(clean - demo.actions).mean() < 0.06
    (noisy,) = fidelity.noise_floor_errors(env, "light switch", 1)
    # Without noise the floor is the restore's own inexactness (a few mm, as replaying the demo itself).
    (quiet,) = fidelity.noise_floor_errors(env, "light switch", 1, action_noise=0.0)
    assert len(noisy) == len(demo.actions) // 10 and quiet.max() < 5e-3 and np.median(noisy) > 2 * np.median(quiet) + 2e-3


def test_the_median_interval_resamples_demonstrations():
    rng = np.random.default_rng(0)
    alike = [rng.normal(1.0, 0.2, size=8) for _ in range(20)]
    low, high = fidelity.median_interval(alike)
    assert low < np.median(np.concatenate(alike)) < high and high - low < 0.2
    # More demonstrations, a narrower interval; demonstrations that differ widen it (windows of one
    # demonstration are resampled together, not as independent draws).
    more_low, more_high = fidelity.median_interval([rng.normal(1.0, 0.2, size=8) for _ in range(200)])
    assert more_high - more_low < (high - low) / 2
    apart = [np.full(8, 0.5 if i % 2 else 1.5) + rng.normal(0, 0.01, size=8) for i in range(20)]
    apart_low, apart_high = fidelity.median_interval(apart)
    assert apart_high - apart_low > 0.5
    assert fidelity.median_interval(alike) == (low, high)  # seeded
    with pytest.raises(ValueError, match="at least one demonstration"):
        fidelity.median_interval([])


@pytest.fixture(scope="module")
def env_and_chained_demo():
    env = KitchenTaskEnv(SUBTASKS)
    (demo,) = fidelity.chained_demonstrations(env, ("light switch", "slide cabinet"), 1)
    return env, demo


def test_a_chained_replay_of_the_demonstration_itself_does_both_subtasks(env_and_chained_demo, window_starts_as_skills):
    env, demo = env_and_chained_demo
    assert demo.subtasks_completed[:2] == ["light switch", "slide cabinet"]
    assert fidelity.first_done_step(demo, "light switch") < fidelity.first_done_step(demo, "slide cabinet")
    replay = fidelity.chain_replay(env, ReplayDecoder(demo), demo, ("light switch", "slide cabinet"))
    assert replay.both and replay.second
    assert len(replay.ee_error) > 0 and replay.ee_error.max() < 5e-3  # metres, as for one subtask


def test_a_chained_replay_that_does_nothing_is_caught(env_and_chained_demo, window_starts_as_skills):
    env, demo = env_and_chained_demo
    replay = fidelity.chain_replay(env, ReplayDecoder(demo, zero=True), demo, ("light switch", "slide cabinet"))
    assert not replay.both and not replay.second
    assert np.median(replay.ee_error) > 0.01


def test_chain_seeds_are_the_pairs_own_and_a_pair_is_two_subtasks():
    forward = fidelity.chain_seeds(("kettle", "bottom burner"), 20)
    assert forward == fidelity.chain_seeds(("kettle", "bottom burner"), 40)[:20]
    assert not set(forward) & set(fidelity.chain_seeds(("bottom burner", "kettle"), 20))
    assert min(forward) > max(fidelity.fidelity_seeds("hinge cabinet", 10_000))
    env = KitchenTaskEnv(SUBTASKS)
    with pytest.raises(ValueError, match="two different subtasks"):
        fidelity.chained_demonstrations(env, ("kettle", "microwave", "light switch"), 1)
    with pytest.raises(ValueError, match="once"):
        fidelity.chained_demonstrations(env, ("kettle", "kettle"), 1)
    with pytest.raises(ValueError, match="Unknown kitchen subtask"):
        fidelity.chained_demonstrations(env, ("kettle", "toaster"), 1)


def test_the_second_part_replays_from_every_boundary_between_the_completions(env_and_chained_demo, window_starts_as_skills):
    env, demo = env_and_chained_demo
    pair = ("light switch", "slide cabinet")
    exact = fidelity.second_part_replays(env, ReplayDecoder(demo), demo, pair)
    begin, end = (fidelity.first_done_step(demo, name) for name in pair)
    windows = [s for s in fidelity.replay_windows(demo, 10) if begin <= s < end]
    # One replay per boundary, counting down to the window in which the demonstration does it.
    assert [ahead for ahead, _ in exact] == list(range(len(windows), 0, -1)) and all(done for _, done in exact)
    idle = fidelity.second_part_replays(env, ReplayDecoder(demo, zero=True), demo, pair)
    # Doing nothing fails from every boundary but perhaps the last (a door already moving may finish).
    assert len(idle) == len(exact) >= 3 and not any(done for ahead, done in idle if ahead > 1)
    with pytest.raises(ValueError, match="before"):
        fidelity.second_part_replays(env, ReplayDecoder(demo), demo, pair[::-1])


def test_a_pair_argument_is_two_different_kitchen_subtasks():
    import argparse

    from sb3_skip.common.arguments import subtask_pair

    assert subtask_pair("kettle, bottom burner") == ("kettle", "bottom burner")
    for text in ("kettle", "kettle,kettle", "kettle,toaster", "microwave,kettle,bottom burner"):
        with pytest.raises(argparse.ArgumentTypeError, match="two different subtasks"):
            subtask_pair(text)


def test_demonstrations_move_at_the_pace_asked(env_and_demo):
    env, _ = env_and_demo
    (steady,) = fidelity.fresh_demonstrations(env, "bottom burner", 1)
    (brisk,) = fidelity.fresh_demonstrations(env, "bottom burner", 1, pace="brisk")
    # The same seed, the same subtask done; the brisk knob descent is 10 env steps shorter.
    assert int(steady.seed) == int(brisk.seed) and "bottom burner" in brisk.subtasks_completed
    assert len(steady.actions) - len(brisk.actions) >= 8
    (floor,) = fidelity.noise_floor_errors(env, "bottom burner", 1, pace="brisk")
    assert len(floor) == len(brisk.actions) // 10
    with pytest.raises(ValueError, match="Unknown pace"):
        fidelity.fresh_demonstrations(env, "bottom burner", 1, pace="hasty")
