"""Scripted recipes for the seven kitchen subtasks.

Each recipe is a generator over actions that starts wherever the previous subtask left the arm
(it first backs away from the furniture, then approaches its own object) and returns whether
the subtask is done. Geometry is read from the simulator's sites and bodies; the approach
directions, gains and grasp strategies are those of ``docs/design.md`` section 2 (scripted experts).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sb3_skip.experts.ik import CLOSE, OPEN, frame, rot_axis, rot_z
from sb3_skip.experts.motion import PACES, Actions, MotionContext

#: Default gripper orientation: approach along world +y (into the kitchen), fingers along x.
FRONT = frame(np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]))
#: The end effector stays at or below this y in front of the hood / wall (m).
SAFE_Y = 0.42
#: Before a subtask the arm returns to its rest posture if any joint is further from it (rad).
HOME_TOLERANCE = 0.4
#: Door pull strokes: speed cap (m / step) and most steps per stroke. Long, fast strokes with a
#: re-grasp in between open a door in a few strokes; the handle slips only after about 10 steps.
PULL_SPEED, PULL_TIMEOUT = 0.04, 10


def _grip_state(ctx: MotionContext) -> float:
    return OPEN if ctx.data.qpos[7] > 0.02 else CLOSE


def retreat(ctx: MotionContext, max_y: float = SAFE_Y, needs_rest: bool = False) -> Actions:
    """Back away from the furniture (toward the robot) before travelling to the next object.

    :param needs_rest: the next approach needs the arm's rest posture (the brisk pace skips the
        return to it otherwise; the steady pace always returns)
    """
    pos = ctx.arm.position
    if pos[1] > max_y:
        target = np.array([pos[0], max_y, max(pos[2], 1.75)])
        yield from ctx.move(target, ctx.arm.rotation, _grip_state(ctx), tol=0.03, rot_tol=0.5, timeout=20)
    # Redundant IK keeps whatever arm posture the last subtask ended in; from a twisted one the
    # microwave's and the hinge door's approaches can stall at joint limits, so return to the rest
    # posture first. The other approaches reach their objects from any posture the recipes leave.
    rest = ctx.arm.REST_POSTURE
    if (needs_rest or PACES[ctx.pace].rest_before_every_subtask) and np.max(np.abs(ctx.data.qpos[:7] - rest)) > HOME_TOLERANCE:
        yield from ctx.go_to_posture(rest, _grip_state(ctx))
    return True


def light_switch(ctx: MotionContext) -> Actions:
    """Push the light switch lever toward -x with the closed gripper."""
    yield from retreat(ctx)
    tip = ctx.site("light_site")
    yield from ctx.approach(tip + np.array([0.07, -0.2, 0.0]), FRONT, CLOSE, tol=0.025)
    yield from ctx.move(tip + np.array([0.07, -0.06, 0.0]) + ctx.offset(contact=True), FRONT, CLOSE, tol=0.01)
    start = tip + np.array([0.06, -0.01, 0.0]) + ctx.offset(contact=True)
    start[1] = min(start[1], 0.62)
    yield from ctx.move(start, FRONT, CLOSE, speed=0.02, tol=0.008)
    yield from ctx.move(start - np.array([0.12, 0.0, 0.0]), FRONT, CLOSE, speed=0.03, tol=0.01, timeout=12)
    yield from ctx.move(ctx.arm.position + np.array([0.0, -0.1, 0.0]), FRONT, CLOSE, tol=0.03, timeout=10)
    return ctx.done("light switch")


def slide_cabinet(ctx: MotionContext) -> Actions:
    """Push the sliding cabinet door open toward +x with the closed gripper."""
    yield from retreat(ctx)
    handle = ctx.site("slide_site")
    yield from ctx.approach(handle + np.array([-0.07, -0.15, 0.0]), FRONT, CLOSE, tol=0.025)
    start = handle + np.array([-0.07, 0.0, 0.0]) + ctx.offset(contact=True)
    yield from ctx.move(start, FRONT, CLOSE, speed=0.03, tol=0.01)
    yield from ctx.move(start + np.array([0.22, 0.0, 0.0]), FRONT, CLOSE, speed=0.04, tol=0.015, timeout=14)
    yield from ctx.move(ctx.arm.position + np.array([0.0, -0.12, 0.0]), FRONT, CLOSE, tol=0.03, timeout=10)
    return ctx.done("slide cabinet")


def _burner(ctx: MotionContext, subtask: str, site: str, tilt: float, turn: float) -> Actions:
    """Grasp a knob's vertical bar and turn the hand by ``turn`` rad about world +y; grasp again if
    the knob fell short of its goal."""
    yield from retreat(ctx)
    approach = np.array([0.0, np.cos(tilt), -np.sin(tilt)])
    grasp_rot = frame(approach, np.array([1.0, 0.0, 0.0]))
    knob = ctx.site(site)
    yield from ctx.approach(knob - 0.12 * approach, grasp_rot, OPEN)
    # The bar stops the fingers short of the target, so the descent ends by its timeout (the pace's:
    # 10 steps are 0.1 m at 0.02 m / step).
    descent = PACES[ctx.pace].knob_descent
    for _ in range(3):
        yield from ctx.move(knob - 0.02 * approach, grasp_rot, OPEN, speed=0.02, tol=0.006, timeout=descent)
        yield from ctx.hold(3, CLOSE)
        grasp = ctx.arm.position
        turned = rot_axis(np.array([0.0, 1.0, 0.0]), turn) @ grasp_rot
        yield from ctx.hold(15, CLOSE, pos=grasp, rot=turned)
        yield from ctx.hold(2, OPEN, pos=grasp, rot=turned)
        yield from ctx.move(grasp - 0.12 * approach, turned, OPEN, tol=0.03, rot_tol=0.5, timeout=10)
        if ctx.done(subtask):
            break
        yield from ctx.move(knob - 0.12 * approach, grasp_rot, OPEN, tol=0.008, timeout=30)
    return ctx.done(subtask)


def bottom_burner(ctx: MotionContext) -> Actions:
    """Turn the bottom-left burner knob (knob 2)."""
    return (yield from _burner(ctx, "bottom burner", "knob2_site", tilt=0.3, turn=1.3))


def top_burner(ctx: MotionContext) -> Actions:
    """Turn the top-left burner knob (knob 4).

    The fingers slip more on this knob: a 1.3 rad turn (the bottom knob's) left it 0.19 rad from its
    goal, inside the 0.3 completion threshold by a margin an imitation loses; 1.7 rad brings it to
    0.01 (median of 80 demonstrations).
    """
    return (yield from _burner(ctx, "top burner", "knob4_site", tilt=0.1, turn=1.7))


def _door(
    ctx: MotionContext,
    subtask: str,
    handle_site: str,
    hinge_body: str,
    door_yaw: Callable[[], float],
    stroke: float,
    target_angle: float,
    max_strokes: int,
) -> Actions:
    """Open a hinged door by short pull strokes about its hinge, re-grasping the handle each time.

    The fingers hold only about 10 N, so a pinched handle slips toward the fingertips under a long
    pull; strokes of a few centimetres with a re-grasp keep it between the pads.
    """

    def grasp_rot() -> np.ndarray:
        return rot_z(door_yaw()) @ FRONT

    def approach() -> np.ndarray:
        return grasp_rot()[:, 2]

    yield from retreat(ctx, needs_rest=True)
    handle = ctx.site(handle_site)
    yield from ctx.approach(handle - 0.12 * approach(), grasp_rot(), OPEN)
    hinge = ctx.body(hinge_body)
    for _ in range(max_strokes):
        if ctx.joint(subtask)[-1] * np.sign(stroke) >= abs(target_angle):
            break
        handle = ctx.site(handle_site)
        yield from ctx.move(handle - 0.03 * approach(), grasp_rot(), OPEN, speed=0.03, tol=0.015, timeout=8)
        yield from ctx.move(lambda: ctx.site(handle_site), grasp_rot, OPEN, speed=0.02, tol=0.008, timeout=6)
        yield from ctx.hold(2, CLOSE)
        turn = rot_z(stroke)
        pivot = np.array([hinge[0], hinge[1], 0.0])
        pulled = pivot + turn @ (ctx.site(handle_site) - pivot)
        pulled_rot = turn @ grasp_rot()
        yield from ctx.move(pulled, pulled_rot, CLOSE, speed=PULL_SPEED, tol=0.004, rot_tol=0.03, timeout=PULL_TIMEOUT)
        yield from ctx.hold(2, OPEN)
    yield from ctx.move(ctx.arm.position - 0.1 * approach(), grasp_rot(), OPEN, tol=0.03, rot_tol=0.5, timeout=10)
    return ctx.done(subtask)


def microwave(ctx: MotionContext) -> Actions:
    """Open the microwave door (it swings toward negative angles)."""
    return (
        yield from _door(
            ctx,
            "microwave",
            "microhandle_site",
            "microdoorroot",
            door_yaw=lambda: 0.3 + float(ctx.joint("microwave")[0]),
            stroke=-0.4,
            target_angle=-0.52,
            max_strokes=8,
        )
    )


def hinge_cabinet(ctx: MotionContext) -> Actions:
    """Open the right door of the hinged cabinet (it swings counter-clockwise seen from above)."""
    return (
        yield from _door(
            ctx,
            "hinge cabinet",
            "hinge_site2",
            "hingerightdoor",
            door_yaw=lambda: float(ctx.joint("hinge cabinet")[1]),
            stroke=0.4,
            target_angle=1.22,
            max_strokes=20,
        )
    )


def kettle(ctx: MotionContext) -> Actions:
    """Lift the kettle by its handle, carry it onto the top-left burner and let go."""
    tilt = 0.6
    approach = np.array([0.0, np.sin(tilt), -np.cos(tilt)])
    grasp_rot = frame(approach, np.array([0.0, 1.0, 0.0]))
    yield from retreat(ctx)
    handle = ctx.site("kettle_site")
    # Stage only above the handle: a staging point beside the kettle knocks it over.
    yield from ctx.approach(
        handle - 0.12 * approach, grasp_rot, OPEN, tol=0.008, stage_low=(-0.06, -0.1, 0.03), stage_high=(0.06, 0.0, 0.1)
    )
    for _ in range(3):
        # The handle leaves about 7 mm per finger: descend slowly, and if the fingers close on
        # nothing (or the descent stalled on the handle), go back up and try again.
        yield from ctx.move(lambda: ctx.site("kettle_site"), grasp_rot, OPEN, speed=0.015, tol=0.006, timeout=25)
        yield from ctx.hold(3, CLOSE)
        if ctx.data.qpos[7] > 0.004 and np.linalg.norm(ctx.arm.position - ctx.site("kettle_site")) < 0.02:
            break
        yield from ctx.hold(2, OPEN)
        yield from ctx.move(lambda: ctx.site("kettle_site") - 0.12 * approach, grasp_rot, OPEN, tol=0.008, timeout=25)
    handle = ctx.site("kettle_site")
    lift = np.array([0.0, 0.0, 0.07])
    yield from ctx.move(handle + lift, grasp_rot, CLOSE, speed=0.02, tol=0.01, timeout=15)
    goal_handle = handle + (np.array([-0.23, 0.75, 1.62]) - ctx.body("kettle"))
    yield from ctx.move(goal_handle + lift, grasp_rot, CLOSE, speed=0.025, tol=0.012, timeout=40)
    yield from ctx.move(goal_handle + np.array([0.0, 0.0, 0.01]), grasp_rot, CLOSE, speed=0.015, tol=0.008, timeout=15)
    yield from ctx.hold(2, OPEN)
    yield from ctx.move(ctx.arm.position - 0.12 * approach, grasp_rot, OPEN, tol=0.03, rot_tol=0.5, timeout=10)
    return ctx.done("kettle")


#: Recipe of each subtask.
RECIPES: dict[str, Callable[[MotionContext], Actions]] = {
    "microwave": microwave,
    "kettle": kettle,
    "bottom burner": bottom_burner,
    "top burner": top_burner,
    "light switch": light_switch,
    "slide cabinet": slide_cabinet,
    "hinge cabinet": hinge_cabinet,
}
