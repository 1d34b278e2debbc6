"""Scripted kitchen experts: chain subtask recipes into (multi-modal) demonstrations."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence

import gymnasium as gym
import numpy as np

from sb3_skip.envs.episode import EpisodeRecord
from sb3_skip.envs.kitchen import SUBTASKS, validate_subtasks
from sb3_skip.envs.recording import EpisodeRecorder
from sb3_skip.experts.ik import ControllerGains
from sb3_skip.experts.motion import ExpertStyle, MotionContext
from sb3_skip.experts.recipes import RECIPES

#: Ordered subtask lists that demonstrations never perform whole by default (tasks mkb and kbc):
#: as in D4RL, the evaluation sequences are never shown in one demonstration.
HELD_OUT_SEQUENCES: tuple[tuple[str, ...], ...] = (
    ("microwave", "kettle", "bottom burner"),
    ("kettle", "bottom burner", "slide cabinet"),
)

#: Pairs (a, b) that a demonstration never performs in the order a before b: the opened right door
#: of the hinged cabinet swings in front of the sliding door's handle.
BLOCKED_ORDERS: tuple[tuple[str, str], ...] = (("hinge cabinet", "slide cabinet"),)


def contains_sequence(subtasks: Sequence[str], sequence: Sequence[str]) -> bool:
    """Whether ``sequence`` appears as consecutive elements of ``subtasks``."""
    n = len(sequence)
    return any(tuple(subtasks[i : i + n]) == tuple(sequence) for i in range(len(subtasks) - n + 1))


#: Probability of each subtask being a demonstration's first. Teleoperated kitchen play (D4RL's
#: demonstrations) mostly starts at the microwave or the kettle; the evaluation tasks start there
#: too, so a prior learned from the start state must know those first moves. The rest share 20%.
FIRST_SUBTASK_WEIGHTS: dict[str, float] = {
    "microwave": 0.45,
    "kettle": 0.35,
    "bottom burner": 0.04,
    "top burner": 0.04,
    "light switch": 0.04,
    "slide cabinet": 0.04,
    "hinge cabinet": 0.04,
}

#: Successor weights of the ``chained`` ordering (``sb3-skip collect --ordering chained``): after each
#: key, the subtask named inside is this many times as likely as each other remaining one (with six
#: remaining, one half). They are the transitions the evaluation tasks chain (microwave -> kettle,
#: kettle -> bottom burner, bottom burner -> slide cabinet). A uniform order makes each of them 1 in
#: 6, so a prior learned from it seldom proposes a task's next subtask. :data:`HELD_OUT_SEQUENCES`
#: still hold: no demonstration does mkb or kbc whole.
CHAINED_SUCCESSOR_WEIGHTS: dict[str, dict[str, float]] = {
    "microwave": {"kettle": 5.0},
    "kettle": {"bottom burner": 5.0},
    "bottom burner": {"slide cabinet": 5.0},
}

#: Named orderings of the demonstrations' subtasks after the first (``None``: uniform).
SUBTASK_ORDERINGS: dict[str, dict[str, dict[str, float]] | None] = {
    "uniform": None,
    "chained": CHAINED_SUCCESSOR_WEIGHTS,
}


def _validate_weights(weights: Mapping[str, float], what: str) -> None:
    unknown = set(weights) - set(SUBTASKS)
    if unknown:
        raise ValueError(f"Unknown subtasks in {what}: {sorted(unknown)}. Valid subtasks: {list(SUBTASKS)}")
    bad = {name: w for name, w in weights.items() if not (np.isfinite(w) and w >= 0)}
    if bad:
        raise ValueError(f"Weights in {what} must be finite and >= 0, got {bad}.")


def _allowed(seq: Sequence[str], held_out: Sequence[Sequence[str]]) -> bool:
    """Whether an ordered list avoids every held-out sequence and every blocked order."""
    blocked = any(a in seq and b in seq and seq.index(a) < seq.index(b) for a, b in BLOCKED_ORDERS)
    return not blocked and not any(contains_sequence(seq, h) for h in held_out)


def _draw_rest(
    rng: np.random.Generator,
    first: int,
    n: int,
    successor_weights: Mapping[str, Mapping[str, float]],
    held_out: Sequence[Sequence[str]],
) -> list[int]:
    """Draw ``n`` further distinct subtasks one by one, each weighted by its predecessor's successors.

    A candidate that would complete a held-out sequence or a blocked order is left out of that draw,
    so the preferred successors keep their weight (rejecting whole sequences would halve it).
    """
    chosen = [first]
    for _ in range(n):
        names = [SUBTASKS[i] for i in chosen]
        weights = successor_weights.get(names[-1], {})
        candidates = [
            (i, w)
            for i in range(len(SUBTASKS))
            if i not in chosen and (w := float(weights.get(SUBTASKS[i], 1.0))) > 0 and _allowed([*names, SUBTASKS[i]], held_out)
        ]
        if not candidates:
            break  # too short: the caller draws again
        w = np.array([w for _, w in candidates])
        chosen.append(candidates[int(rng.choice(len(candidates), p=w / w.sum()))][0])
    return chosen[1:]


def sample_subtask_sequence(
    rng: np.random.Generator,
    lengths: Sequence[int] = (3, 4),
    held_out: Sequence[Sequence[str]] = HELD_OUT_SEQUENCES,
    first_weights: Mapping[str, float] | None = FIRST_SUBTASK_WEIGHTS,
    successor_weights: Mapping[str, Mapping[str, float]] | None = None,
) -> list[str]:
    """Draw an ordered combination of distinct subtasks that contains no held-out sequence.

    The first subtask is drawn from ``first_weights``, the others uniformly in random order, or, with
    ``successor_weights``, one by one, each weighted by the subtask before it.
    Orders in :data:`BLOCKED_ORDERS` (physically obstructed) are never drawn.

    :param rng: random generator
    :param lengths: allowed numbers of subtasks, drawn uniformly
    :param held_out: consecutive sequences a demonstration must not perform
    :param first_weights: relative probability of each subtask coming first (missing ones: 0);
        ``None`` draws the first subtask uniformly too
    :param successor_weights: for a subtask, the relative weight of each subtask coming right after it
        (missing ones: 1, 0: never), e.g. :data:`CHAINED_SUCCESSOR_WEIGHTS`; ``None``: uniform (the draw of
        ``--ordering uniform``: one random permutation of the other subtasks)
    """
    if first_weights is None:
        first_weights = {name: 1.0 for name in SUBTASKS}
    _validate_weights(first_weights, "first_weights")
    if successor_weights is not None:
        _validate_weights(dict.fromkeys(successor_weights, 1.0), "successor_weights")
        for name, weights in successor_weights.items():
            _validate_weights(weights, f"successor_weights[{name!r}]")
    p = np.array([float(first_weights.get(name, 0.0)) for name in SUBTASKS])
    if p.sum() <= 0:
        raise ValueError("first_weights must give at least one subtask a positive weight.")
    p /= p.sum()
    for _ in range(1000):
        n = int(rng.choice(lengths))
        first = int(rng.choice(len(SUBTASKS), p=p))
        if successor_weights is None:
            rest = [i for i in rng.permutation(len(SUBTASKS)) if i != first][: n - 1]
        else:
            rest = _draw_rest(rng, first, n - 1, successor_weights, held_out)
        seq = [SUBTASKS[i] for i in (first, *rest)]
        if len(seq) == n and _allowed(seq, held_out):
            return seq
    raise RuntimeError("Could not draw a subtask sequence that avoids the held-out sequences.")


class ScriptedExpert:
    """A controller that performs an ordered list of subtasks in a kitchen env.

    It reads the simulator state of ``env.unwrapped`` (FrankaKitchen-v1) at every step, so it
    starts from wherever the arm and the objects are.

    :param env: a kitchen env (any wrapper of FrankaKitchen-v1)
    :param subtasks: the ordered subtasks to perform
    :param rng: random generator for the style and the action noise
    :param style: how the demonstration moves; ``None`` draws one at random, use
        ``ExpertStyle()`` for the plain, unrandomised controller
    :param action_noise: standard deviation of Gaussian noise added to every action
    :param gains: the arm controller's gains; ``None`` uses the defaults (smoothed, unsaturated
        commands), :data:`~sb3_skip.experts.ik.UNSMOOTHED_GAINS` the unsmoothed controller (full speed
        at once, entry-wise clip; docs/design.md section 2)
    :param pace: how it goes from one subtask to the next, a key of :data:`~sb3_skip.experts.motion.PACES`
        (:class:`~sb3_skip.experts.motion.Pace`: ``steady``, ``brisk``, ``brisk-full-descent``)
    """

    def __init__(
        self,
        env: gym.Env,
        subtasks: Sequence[str],
        rng: np.random.Generator,
        style: ExpertStyle | None = None,
        action_noise: float = 0.0,
        gains: ControllerGains | None = None,
        pace: str = "steady",
    ):
        kitchen = env.unwrapped
        self.subtasks = list(validate_subtasks(subtasks))
        self.rng = rng
        self.style = ExpertStyle.sample(rng) if style is None else style
        self.action_noise = action_noise
        self.ctx = MotionContext(kitchen.model, kitchen.data, kitchen.robot_env.dt, rng, self.style, gains, pace)
        self.failed: str | None = None
        self._actions = self._plan()

    def _plan(self) -> Iterator[np.ndarray]:
        for subtask in self.subtasks:
            yield from self.ctx.maybe_pause()
            done = yield from RECIPES[subtask](self.ctx)
            if not done:
                self.failed = subtask
                return

    def act(self) -> np.ndarray | None:
        """The next action, or ``None`` once every subtask is performed (or one failed)."""
        action = next(self._actions, None)
        if action is None:
            return None
        #: The controller's own command before the noise (what a noise-free imitator would execute).
        self.clean_action = np.clip(action, -1.0, 1.0).astype(np.float32)
        if self.action_noise > 0:
            action = action + self.rng.normal(0.0, self.action_noise, size=action.shape)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def rollout_expert(
    env: gym.Env,
    subtasks: Sequence[str],
    seed: int,
    action_noise: float = 0.0,
    style: ExpertStyle | None = None,
    max_steps: int = 600,
    return_clean_actions: bool = False,
    gains: ControllerGains | None = None,
    pace: str = "steady",
) -> EpisodeRecord | tuple[EpisodeRecord, np.ndarray]:
    """Run a scripted demonstration from the env's reset state and record it.

    :param env: a :class:`~sb3_skip.envs.kitchen.KitchenTaskEnv` (its time limit, if any, is ignored)
    :param subtasks: the ordered subtasks to perform
    :param seed: seeds the reset, the style and the noise
    :param action_noise: standard deviation of the action noise
    :param style: ``None`` draws a random style from the seed
    :param max_steps: the demonstration is cut after this many steps
    :param return_clean_actions: also return the expert's actions before the noise, shape (T, 9)
        (the recorded, executed actions are unchanged)
    :param gains: the arm controller's gains (see :class:`ScriptedExpert`)
    :param pace: a key of :data:`~sb3_skip.experts.motion.PACES` (see :class:`ScriptedExpert`)
    :return: the episode; ``subtasks_completed`` lists what became done, in order
    """
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    expert = ScriptedExpert(env, subtasks, rng, style=style, action_noise=action_noise, gains=gains, pace=pace)
    recorder = EpisodeRecorder(obs, env.unwrapped.data)
    clean = []
    for _ in range(max_steps):
        action = expert.act()
        if action is None:
            break
        clean.append(expert.clean_action)
        obs, _, _, _, _ = env.step(action)
        recorder.add(action, obs)
    record = recorder.record("expert", seed, subtasks_attempted=subtasks)
    if return_clean_actions:
        return record, np.asarray(clean, dtype=np.float32).reshape(-1, env.action_space.shape[0])
    return record
