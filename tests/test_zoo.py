"""The packaged RL Zoo configs train the registered kitchen ids through rl_zoo3 itself."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_rl_zoo_trains_sac_on_a_kitchen_task(tmp_path):
    command = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "sac",
        "--env",
        "KitchenMicrowave-v0",
        "--gym-packages",
        "sb3_skip",
        "--conf-file",
        str(ROOT / "zoo_configs" / "atomic_sac.yml"),
        "-n",
        "300",
        "-params",
        "learning_starts:100",
        "buffer_size:1000",
        "--eval-freq",
        "-1",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
        "--log-interval",
        "-1",
    ]
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=280)
    assert result.returncode == 0, result.stderr[-3000:]
    run = tmp_path / "sac" / "KitchenMicrowave-v0_1"
    assert (run / "KitchenMicrowave-v0.zip").is_file()
    assert (run / "KitchenMicrowave-v0" / "config.yml").is_file()


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_sb3_skip_train_runs_prior_sac_through_the_zoo(tmp_path):
    command = [
        sys.executable,
        "-m",
        "sb3_skip.cli.main",
        "train",
        "--algo",
        "sac",
        "--env",
        "KitchenMicrowave-v0",
        "-n",
        "40",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
        "--eval-freq",
        "20",
        "--eval-episodes",
        "1",
        "-params",
        "learning_starts:20",
        "buffer_size:500",
        "batch_size:16",
    ]
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=280)
    assert result.returncode == 0, result.stderr[-3000:]
    run = tmp_path / "sac" / "KitchenMicrowave-v0_1"
    for name in (
        "KitchenMicrowave-v0.zip",
        "best_model.zip",
        "evaluations.npz",
        "0.monitor.csv",
        "KitchenMicrowave-v0/config.yml",
    ):
        assert (run / name).is_file(), name
    from sb3_skip.algos import PriorSAC

    model = PriorSAC.load(run / "KitchenMicrowave-v0.zip")
    assert model.policy.prior is not None and model.num_timesteps == 40
    assert "task_success" in result.stdout and "subtasks_completed" in result.stdout  # TaskProgressCallback


def test_train_refuses_unknown_algorithms_and_envs(tmp_path, capsys):
    from sb3_skip.cli.main import main

    assert main(["train", "--algo", "a2c", "--env", "KitchenMicrowave-v0", "-f", str(tmp_path)]) == 2
    assert "available" in capsys.readouterr().err
    assert main(["train", "--env", "CartPole-v1", "-f", str(tmp_path)]) == 2
    assert "no entry for CartPole-v1" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # unknown options are passed through only by `train`
        main(["collect", "--bogus"])


@pytest.mark.slow
def test_any_ordered_subtask_list_trains_from_the_command_line(tmp_path):
    from sb3_skip.zoo.train import CONFIG_DIR, resolve_config

    for algo in sorted(p.stem for p in CONFIG_DIR.glob("*.yml") if p.stem != "preferences"):
        if algo == "flat_sac":
            continue  # needs a flat prior checkpoint (its own test)
        assert "KitchenTask-v0" in resolve_config(algo, "KitchenTask-v0", None, tmp_path).read_text()
    command = [
        sys.executable,
        "-m",
        "sb3_skip.cli.main",
        "train",
        "--algo",
        "sac",
        "--env",
        "KitchenTask-v0",
        "--env-kwargs",
        "subtasks:['light switch','slide cabinet']",
        "-n",
        "30",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
        "--eval-freq",
        "20",
        "--eval-episodes",
        "1",
        "-params",
        "learning_starts:10",
        "buffer_size:500",
        "batch_size:16",
    ]
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=280)
    assert result.returncode == 0, result.stderr[-3000:]
    config = (tmp_path / "sac" / "KitchenTask-v0_1" / "KitchenTask-v0" / "args.yml").read_text()
    assert "light switch" in config and "slide cabinet" in config
