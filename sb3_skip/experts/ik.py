"""Differential inverse kinematics for the kitchen's Franka arm, emitting FrankaKitchen-v1 actions.

FrankaKitchen-v1 takes normalised joint velocities: the servo target becomes the last observed
joint position plus ``clip(2 a) * dt``. The position servos reach only part of a commanded step
within one env step and sag under gravity, so :class:`ArmController` solves damped least squares
for a Cartesian twist, drops joints that would cross their limits, and compensates servo lag and
gravity before converting the joint step into an action. The step is smoothed (it grows and
changes by a bounded amount per env step) and scaled as a whole to stay unsaturated, because the
demonstrations are there to be imitated by skills.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

#: Finger commands (a[7:9]): +1 opens, -1 closes.
OPEN, CLOSE = 1.0, -1.0
#: Number of arm joints (the fingers are the last two of the 9 actuators).
ARM_DOF = 7


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Axis-angle vector (world frame) that rotates ``current`` onto ``target`` (3x3 matrices)."""
    err = target @ current.T
    angle = np.arccos(np.clip((np.trace(err) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.array([err[2, 1] - err[1, 2], err[0, 2] - err[2, 0], err[1, 0] - err[0, 1]])
    norm = np.linalg.norm(axis)
    if norm < 1e-9:
        if angle < 1e-6:
            return np.zeros(3)
        # 180 degrees: any axis of the symmetric part.
        w, v = np.linalg.eigh((err + err.T) / 2.0)
        return v[:, np.argmax(w)] * angle
    return axis / norm * angle


def frame(approach: np.ndarray, fingers: np.ndarray) -> np.ndarray:
    """Gripper orientation with its z axis along ``approach`` and y (finger opening) along ``fingers``.

    ``fingers`` is orthogonalised against ``approach``.
    """
    z = approach / np.linalg.norm(approach)
    y = fingers - np.dot(fingers, z) * z
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=1)


def rot_z(angle: float) -> np.ndarray:
    """Rotation about the world z axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation about a unit axis (Rodrigues)."""
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


@dataclass
class ControllerGains:
    """Gains of :class:`ArmController` (measured to work on FrankaKitchen-v1).

    :param damping: damped-least-squares lambda
    :param pos_gain: fraction of the position error corrected per step
    :param max_lin_step: cap on the Cartesian step (m / env step)
    :param rot_gain: fraction of the orientation error corrected per step
    :param max_rot_step: cap on the rotation step (rad / env step)
    :param null_gain: pull toward the rest posture in the Jacobian's null space
    :param limit_margin: joints this close to a limit (rad) are not pushed further
    :param max_accel: most the joint step's norm may grow from one env step to the next (rad /
        step^2), so motions start smoothly; ``None`` lets it jump to full speed at once
    :param max_turn: most the joint step (a vector) may change from one env step to the next (rad /
        step^2): it bounds turning and braking too (from full speed, about 0.08 rad, two steps)
    :param max_action: the arm's joint-velocity command is scaled down (its direction kept) so no
        entry exceeds this; ``None`` leaves it to the clip entry by entry, which bends the direction
    """

    damping: float = 0.05
    pos_gain: float = 0.6
    max_lin_step: float = 0.035
    rot_gain: float = 0.5
    max_rot_step: float = 0.2
    null_gain: float = 0.05
    limit_margin: float = 0.03
    max_accel: float | None = 0.025
    max_turn: float | None = 0.05
    max_action: float | None = 0.9


#: The unsmoothed controller: full speed at once, entry-wise clip (what the smoothing avoids; docs/design.md section 2).
UNSMOOTHED_GAINS = ControllerGains(max_accel=None, max_turn=None, max_action=None)


class ArmController:
    """Turns an end-effector pose target into a FrankaKitchen-v1 action.

    :param model: the kitchen's ``mujoco.MjModel``
    :param data: the kitchen's ``mujoco.MjData`` (read, never written)
    :param dt: env step duration (frame_skip x timestep)
    :param gains: controller gains
    """

    #: Share of a commanded joint step that the servos cover within one env step (joints 1-7).
    SERVO_EFFICIENCY = np.array([0.5, 0.5, 0.5, 0.5, 0.62, 0.62, 0.62])
    #: Reset posture with joint 2 moved inside its limit; the null-space pull keeps IK near it.
    REST_POSTURE = np.array([0.148, -1.6, 1.844, -2.477, 0.26, 0.713, 1.595])

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, dt: float, gains: ControllerGains | None = None):
        self.model = model
        self.data = data
        self.dt = dt
        self.gains = gains or ControllerGains()
        self.site_id = model.site("end_effector").id
        self.joint_low = model.jnt_range[:ARM_DOF, 0].copy()
        self.joint_high = model.jnt_range[:ARM_DOF, 1].copy()
        self.kp = model.actuator_gainprm[:ARM_DOF, 0].copy()
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._last_step = np.zeros(ARM_DOF)  # the joint step last commanded, after smoothing and scaling

    @property
    def position(self) -> np.ndarray:
        """End-effector site position (world)."""
        return self.data.site_xpos[self.site_id].copy()

    @property
    def rotation(self) -> np.ndarray:
        """End-effector site orientation (3x3, columns = site axes in world)."""
        return self.data.site_xmat[self.site_id].reshape(3, 3).copy()

    def twist_to(self, target_pos: np.ndarray, target_rot: np.ndarray, max_lin_step: float | None = None) -> np.ndarray:
        """The Cartesian step (dx, dw) toward a pose, scaled by the gains and capped."""
        g = self.gains
        cap = g.max_lin_step if max_lin_step is None else max_lin_step
        dp = g.pos_gain * (np.asarray(target_pos) - self.position)
        norm = np.linalg.norm(dp)
        if norm > cap:
            dp *= cap / norm
        dw = g.rot_gain * rotation_error(target_rot, self.rotation)
        norm = np.linalg.norm(dw)
        if norm > g.max_rot_step:
            dw *= g.max_rot_step / norm
        return np.concatenate([dp, dw])

    def joint_step(self, twist: np.ndarray) -> np.ndarray:
        """Damped least squares for a twist, dropping joints that would cross a limit."""
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.site_id)
        jac = np.vstack([self._jacp[:, :ARM_DOF], self._jacr[:, :ARM_DOF]])
        q = self.data.qpos[:ARM_DOF]
        g = self.gains
        active = np.ones(ARM_DOF, dtype=bool)
        null_pull = g.null_gain * (self.REST_POSTURE - q)
        dq = np.zeros(ARM_DOF)
        for _ in range(4):
            j = jac[:, active]
            inv = j.T @ np.linalg.inv(j @ j.T + g.damping**2 * np.eye(6))
            step = inv @ twist
            null = (np.eye(j.shape[1]) - inv @ j) @ null_pull[active]
            dq = np.zeros(ARM_DOF)
            dq[active] = step + null
            blocked = ((q + dq < self.joint_low + g.limit_margin) & (dq < 0)) | (
                (q + dq > self.joint_high - g.limit_margin) & (dq > 0)
            )
            if not np.any(blocked & active):
                break
            active &= ~blocked
        return dq

    def joint_action(self, target_q: np.ndarray, grip: float, max_step: float = 0.1) -> np.ndarray:
        """The action that moves the arm joints straight toward a posture (at most ``max_step`` rad)."""
        dq = np.clip(np.asarray(target_q) - self.data.qpos[:ARM_DOF], -max_step, max_step)
        return self._to_action(dq, grip)

    def _to_action(self, dq: np.ndarray, grip: float) -> np.ndarray:
        dq = self._smooth(dq)
        # The servo covers only part of the commanded step per env step, and holds against
        # gravity only if the target leads the joint by bias / kp.
        motion = dq / self.SERVO_EFFICIENCY / (2.0 * self.dt)
        hold = self.data.qfrc_bias[:ARM_DOF] / self.kp / (2.0 * self.dt)
        motion *= self._motion_scale(motion, hold)
        self._last_step = motion * self.SERVO_EFFICIENCY * 2.0 * self.dt
        action = np.empty(9)
        action[:ARM_DOF] = motion + hold
        action[ARM_DOF:] = grip
        return np.clip(action, -1.0, 1.0)

    def _smooth(self, dq: np.ndarray) -> np.ndarray:
        """Limit how much the joint step changes and grows: abrupt commands are what an imitator
        reproduces worst (the skill-fidelity benchmark's tail)."""
        turn, accel = self.gains.max_turn, self.gains.max_accel
        if turn is not None:
            change = dq - self._last_step
            norm = float(np.linalg.norm(change))
            if norm > turn:
                dq = self._last_step + change * turn / norm
        norm, allowed = float(np.linalg.norm(dq)), float(np.linalg.norm(self._last_step))
        if accel is not None and norm > allowed + accel:
            dq = dq * (allowed + accel) / norm
        return dq

    def _motion_scale(self, motion: np.ndarray, hold: np.ndarray) -> float:
        """Largest factor <= 1 that keeps every arm entry of ``motion + hold`` within ``max_action``."""
        limit = self.gains.max_action
        if limit is None:
            return 1.0
        room = np.where(motion > 0, limit - hold, -limit - hold)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratios = np.where(np.abs(motion) > 1e-9, room / motion, np.inf)
        return float(np.clip(ratios.min(), 0.0, 1.0))

    def action(
        self, target_pos: np.ndarray, target_rot: np.ndarray, grip: float, max_lin_step: float | None = None
    ) -> np.ndarray:
        """The 9-dim action that moves the end effector toward a pose with a finger command.

        :param target_pos: world position of the ``end_effector`` site
        :param target_rot: world orientation (3x3) of the site
        :param grip: +1 opens the fingers, -1 closes them
        :param max_lin_step: cap on the Cartesian step for this step (m)
        """
        return self._to_action(self.joint_step(self.twist_to(target_pos, target_rot, max_lin_step)), grip)
