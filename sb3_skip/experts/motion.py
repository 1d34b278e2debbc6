"""Motion primitives for scripted kitchen experts: waypoint moves, holds and the demo's style.

A subtask recipe is a generator that yields actions; it is resumed after each env step, so it
always reads the current simulator state. :class:`MotionContext` supplies the primitives
(``yield from ctx.move(...)``) and the per-demonstration randomisation (:class:`ExpertStyle`).
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from dataclasses import dataclass

import mujoco
import numpy as np

from sb3_skip.envs.kitchen import SUBTASK_QPOS_INDICES, is_subtask_done
from sb3_skip.experts.ik import CLOSE, OPEN, ArmController, ControllerGains, rotation_error

Target = np.ndarray | Callable[[], np.ndarray]
Actions = Generator[np.ndarray, None, bool]


@dataclass
class ExpertStyle:
    """How one demonstration moves: drawn at random per demo to make the data multi-modal.

    :param speed_scale: multiplies every speed cap
    :param offset_scale: standard deviation (m) of free-space waypoint offsets
    :param contact_offset_scale: standard deviation (m) of offsets at contact waypoints
    :param pause_prob: probability of a pause before each subtask
    :param max_pause: longest pause (env steps)
    :param via_prob: probability of passing through a random via point between subtasks
    """

    speed_scale: float = 1.0
    offset_scale: float = 0.0
    contact_offset_scale: float = 0.0
    pause_prob: float = 0.0
    max_pause: int = 0
    via_prob: float = 0.0

    @classmethod
    def sample(cls, rng: np.random.Generator) -> ExpertStyle:
        """A random style (the ranges keep every recipe within its tolerances)."""
        return cls(
            speed_scale=float(rng.uniform(0.75, 1.2)),
            offset_scale=float(rng.uniform(0.0, 0.015)),
            contact_offset_scale=float(rng.uniform(0.0, 0.003)),
            pause_prob=float(rng.uniform(0.0, 0.5)),
            max_pause=int(rng.integers(1, 8)),
            via_prob=float(rng.uniform(0.0, 0.6)),
        )


@dataclass(frozen=True)
class Pace:
    """How a demonstration goes from one subtask to the next.

    :param description: one line for help texts
    :param rest_before_every_subtask: return to the rest posture before every subtask (else only
        before the approaches that need it: the doors)
    :param knob_descent: env steps the descent onto a burner's knob lasts (it ends by this timeout:
        the knob's bar stops the fingers short of the target)
    """

    description: str
    rest_before_every_subtask: bool
    knob_descent: int


#: The expert's paces (``ScriptedExpert(pace=...)``, ``sb3-skip collect --pace``): ``steady``
#: returns the arm to its rest posture before every subtask; ``brisk`` only before the subtasks whose
#: approach needs it, and ends a knob's descent sooner, so that chained subtasks follow at about the
#: pace of the kitchen's evaluation horizons (docs/design.md section 2); ``brisk-full-descent`` is
#: brisk with the steady pace's knob descent (the brisk data's skills replay the bottom burner
#: poorly, and the shorter descent is the one part of the brisk pace that changes a single subtask).
PACES = {
    "steady": Pace("the rest posture before every subtask", True, 20),
    "brisk": Pace("the rest posture only where an approach needs it; shorter knob descents", False, 10),
    "brisk-full-descent": Pace("brisk, with the steady pace's knob descents", False, 20),
}


class MotionContext:
    """Reads the kitchen state and provides motion primitives to subtask recipes.

    :param model: the kitchen's ``MjModel``
    :param data: the kitchen's ``MjData``
    :param dt: env step duration
    :param rng: random generator for the style's offsets and pauses
    :param style: the demonstration's style
    :param gains: the arm controller's gains (default: :class:`~sb3_skip.experts.ik.ControllerGains`)
    :param pace: a key of :data:`PACES`: how the recipes go from one subtask to the next
    """

    #: Free-space speed cap (m / step) before the style's scale.
    FREE_SPEED = 0.045

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        dt: float,
        rng: np.random.Generator,
        style: ExpertStyle,
        gains: ControllerGains | None = None,
        pace: str = "steady",
    ):
        if pace not in PACES:
            raise ValueError(f"Unknown pace {pace!r}; valid: {list(PACES)}.")
        self.model = model
        self.data = data
        self.rng = rng
        self.style = style
        self.pace = pace
        self.arm = ArmController(model, data, dt, gains)

    # ---- reading the scene -------------------------------------------------------------
    def site(self, name: str) -> np.ndarray:
        """World position of a site."""
        return self.data.site(name).xpos.copy()

    def body(self, name: str) -> np.ndarray:
        """World position of a body."""
        return self.data.body(name).xpos.copy()

    def joint(self, subtask: str) -> np.ndarray:
        """The joint values that decide a subtask."""
        return self.data.qpos[SUBTASK_QPOS_INDICES[subtask]].copy()

    def done(self, subtask: str) -> bool:
        """Whether a subtask's goal state holds now."""
        return is_subtask_done(self.data.qpos, subtask)

    def offset(self, contact: bool = False) -> np.ndarray:
        """A random waypoint offset of the style's size."""
        scale = self.style.contact_offset_scale if contact else self.style.offset_scale
        return np.clip(self.rng.normal(0.0, scale, size=3), -2.5 * scale - 1e-9, 2.5 * scale + 1e-9)

    # ---- primitives --------------------------------------------------------------------
    def move(
        self,
        pos: Target,
        rot: Target,
        grip: float = OPEN,
        speed: float | None = None,
        tol: float = 0.01,
        rot_tol: float = 0.08,
        timeout: int = 60,
    ) -> Actions:
        """Move the end effector to a pose; returns whether it arrived within ``timeout`` steps.

        :param pos: target position, or a function giving it (for moving objects)
        :param rot: target orientation (3x3), or a function giving it
        :param grip: finger command held during the move
        :param speed: speed cap (m / step) before the style's scale; default free-space speed
        :param tol: position tolerance (m)
        :param rot_tol: orientation tolerance (rad)
        :param timeout: most steps to spend
        """
        cap = (self.FREE_SPEED if speed is None else speed) * self.style.speed_scale
        for _ in range(timeout):
            p = pos() if callable(pos) else pos
            r = rot() if callable(rot) else rot
            if np.linalg.norm(self.arm.position - p) < tol and np.linalg.norm(rotation_error(r, self.arm.rotation)) < rot_tol:
                return True
            yield self.arm.action(p, r, grip, cap)
        return False

    def go_to_posture(self, posture: np.ndarray, grip: float, tol: float = 0.05, timeout: int = 30) -> Actions:
        """Move the arm joints straight to a posture (joint space, no IK)."""
        for _ in range(timeout):
            if np.max(np.abs(self.data.qpos[:7] - posture)) < tol:
                return True
            yield self.arm.joint_action(posture, grip, max_step=0.15 * self.style.speed_scale)
        return False

    def hold(self, steps: int, grip: float, pos: Target | None = None, rot: Target | None = None) -> Actions:
        """Hold a pose (the current one by default) for a number of steps with a finger command."""
        pos = self.arm.position if pos is None else pos
        rot = self.arm.rotation if rot is None else rot
        for _ in range(steps):
            p = pos() if callable(pos) else pos
            r = rot() if callable(rot) else rot
            yield self.arm.action(p, r, grip, self.FREE_SPEED)
        return True

    def maybe_pause(self) -> Actions:
        """Pause for a random number of steps with the style's probability."""
        if self.rng.random() < self.style.pause_prob:
            grip = OPEN if self.data.qpos[7] > 0.02 else CLOSE
            yield from self.hold(int(self.rng.integers(1, self.style.max_pause + 1)), grip)
        return True

    def approach(
        self,
        pre: np.ndarray,
        rot: np.ndarray,
        grip: float,
        tol: float = 0.015,
        stage_low: tuple[float, float, float] = (-0.08, -0.15, -0.05),
        stage_high: tuple[float, float, float] = (0.08, -0.05, 0.08),
    ) -> Actions:
        """Go to a pre-grasp pose, with the style's probability first through a random staging point.

        The staging point lies in front of the pre-grasp pose at about its height, so the arm
        keeps a posture like the demonstrations' (far-away via points twist it into joint limits).
        ``stage_low`` / ``stage_high`` bound the staging offset from ``pre`` (m).
        """
        if self.rng.random() < self.style.via_prob:
            stage = pre + self.rng.uniform(stage_low, stage_high)
            yield from self.move(stage, rot, grip, tol=0.04, rot_tol=0.3, timeout=25)
        # The offset varies the path; the final alignment is exact, as contact moves need it.
        yield from self.move(pre + self.offset(), rot, grip, tol=0.03, rot_tol=0.2)
        return (yield from self.move(pre, rot, grip, tol=tol, rot_tol=0.08))
