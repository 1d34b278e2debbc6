"""Small stand-in envs shared by the tests (imported as ``from fakes import ...``)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class FakeSkillEnv(gym.Env):
    """Skill-env-sized spaces (59-dim kitchen state, 10-dim skill); the skill's first entry opens the microwave.

    :param horizon: skill steps per episode
    :param speed: how far one skill with first entry 0 moves the door (state[31]); it opens at about -0.75
    """

    observation_space = spaces.Box(-np.inf, np.inf, (59,), np.float64)
    action_space = spaces.Box(-1.0, 1.0, (10,), np.float32)

    def __init__(self, horizon: int = 10, speed: float = 0.06):
        self.horizon, self.speed = horizon, speed

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.stage = 0, 0
        self.state = 0.1 * self.np_random.normal(size=59)
        self.state[31] = 0.0
        return self.state.copy(), {"subtasks_completed": 0}

    def step(self, action):
        self.t += 1
        a = np.clip(action, -1, 1)
        self.state[31] -= self.speed * (a[0] + 1.0)
        self.state[:10] += 0.05 * a
        reward = 0.0
        if self.stage == 0 and abs(self.state[31] + 0.75) < 0.3:
            self.stage, reward = 1, 1.0
        return self.state.copy(), reward, self.stage == 1, self.t >= self.horizon, {"subtasks_completed": self.stage}
