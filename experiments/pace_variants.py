"""Which changes to the brisk expert's recipes let its mkb demonstrations fit the 280-step horizon?

Usage: python experiments/pace_variants.py [--variants base no-burner-retreat ...] [--demos 10] [--tasks mk kb mkb kbc]

The brisk pace (``sb3-skip collect --pace brisk``) does kb and kbc within their horizons but not mkb
(its bottom burner at about 292 of 280: ``experiments/results/2026-12-23-demonstration-pace/``). Each
variant changes the recipes for the duration of its measurement only (the package is left as it is):

- ``no-burner-retreat``: a burner's recipe does not back away from the furniture first;
- ``microwave-0.47``: the microwave's strokes stop at 0.47 rad open (the recipe's 0.52; it counts at about 0.45);
- ``fast-carry``: the kettle is carried to its burner at 0.035 m / step (the recipe's 0.025);
- ``all``: the three together;
- ``knob-descent-20``: the burners' descent onto the knob ends after 20 steps, as at the steady pace
  (brisk: 10), the rest of the brisk pace kept (does the shorter descent cost the horizons anything?):
  the pace ``brisk-full-descent`` with the recipes unchanged.

Printed per variant and task (``demonstration_pace.task_pace``, the variant's pace, the dataset's action noise):
when each subtask counts, and how many demonstrations did the whole task within the horizon.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

sys.path.insert(0, str(Path(__file__).resolve().parent))

from demonstration_pace import task_pace  # noqa: E402

import sb3_skip.experts.recipes as recipes  # noqa: E402
from sb3_skip.data.collect import DEMO_ACTION_NOISE  # noqa: E402
from sb3_skip.envs.kitchen import SUBTASKS, KitchenTaskEnv  # noqa: E402
from sb3_skip.experts.motion import MotionContext  # noqa: E402

#: The recipe changes, composable.
CHANGES = ("no-burner-retreat", "microwave-0.47", "fast-carry")
VARIANTS = {"base": (), **{name: (name,) for name in CHANGES}, "all": CHANGES, "knob-descent-20": ()}
#: The pace a variant is measured at (the others: brisk).
VARIANT_PACES = {"knob-descent-20": "brisk-full-descent"}


@contextlib.contextmanager
def changed_recipes(changes: tuple[str, ...]) -> Iterator[None]:
    """The recipes with ``changes`` applied, restored afterwards."""
    saved_burner, saved_door, saved_move = recipes._burner, recipes._door, MotionContext.move
    if "no-burner-retreat" in changes:

        def burner(ctx, subtask, site, tilt, turn):
            retreat = recipes.retreat
            recipes.retreat = lambda *args, **kwargs: iter(())  # backs away in no step
            try:
                return (yield from saved_burner(ctx, subtask, site, tilt, turn))
            finally:
                recipes.retreat = retreat

        recipes._burner = burner
    if "microwave-0.47" in changes:

        def door(ctx, subtask, *args, **kwargs):
            if subtask == "microwave":
                kwargs["target_angle"] = -0.47
            return (yield from saved_door(ctx, subtask, *args, **kwargs))

        recipes._door = door
    if "fast-carry" in changes:

        def move(self, pos, rot, grip=recipes.OPEN, speed=None, tol=0.01, rot_tol=0.08, timeout=60):
            if speed == 0.025 and timeout == 40:  # the only move with these settings: the kettle's carry
                speed = 0.035
            return (yield from saved_move(self, pos, rot, grip, speed, tol, rot_tol, timeout))

        MotionContext.move = move
    try:
        yield
    finally:
        recipes._burner, recipes._door, MotionContext.move = saved_burner, saved_door, saved_move


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--demos", type=int, default=10)
    parser.add_argument("--seed", type=int, default=7000)
    parser.add_argument("--tasks", nargs="+", default=["mk", "kb", "mkb", "kbc"])
    args = parser.parse_args()
    env = KitchenTaskEnv(SUBTASKS)
    for name in args.variants:
        pace = VARIANT_PACES.get(name, "brisk")
        with changed_recipes(VARIANTS[name]):
            for code in args.tasks:
                print(f"[{name}] " + task_pace(env, code, args.demos, args.seed, DEMO_ACTION_NOISE, pace), flush=True)


if __name__ == "__main__":
    main()
