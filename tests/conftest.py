"""Shared test setup: headless rendering must be chosen before mujoco is first imported."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
