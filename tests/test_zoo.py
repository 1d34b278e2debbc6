"""The packaged RL Zoo configs train the registered kitchen ids through rl_zoo3 itself."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.timeout(300)
def test_rl_zoo_trains_sac_on_a_kitchen_task(tmp_path):
    command = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "sac", "--env", "KitchenMicrowave-v0",
        "--gym-packages", "sb3_skip", "--conf-file", str(ROOT / "zoo_configs" / "atomic_sac.yml"),
        "-n", "300", "-params", "learning_starts:100", "buffer_size:1000", "--eval-freq", "-1",
        "-f", str(tmp_path), "--seed", "0", "--log-interval", "-1",
    ]
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=280)
    assert result.returncode == 0, result.stderr[-3000:]
    run = tmp_path / "sac" / "KitchenMicrowave-v0_1"
    assert (run / "KitchenMicrowave-v0.zip").is_file()
    assert (run / "KitchenMicrowave-v0" / "config.yml").is_file()
