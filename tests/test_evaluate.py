"""`sb3-skip evaluate`: the success table and a headless MP4 of an episode."""

import imageio.v2 as imageio
import pytest

from sb3_skip.algos import PriorSAC
from sb3_skip.envs import make_kitchen_task
from sb3_skip.wrappers import SkillEnv


@pytest.mark.slow
def test_evaluate_prints_the_table_and_writes_a_video(tmp_path, capsys):
    from sb3_skip.cli.main import main

    model = PriorSAC(
        "PriorSACPolicy", SkillEnv(make_kitchen_task("m")), seed=0, buffer_size=100, policy_kwargs=dict(net_arch=[32, 32])
    )
    model.save(tmp_path / "agent.zip")
    video = tmp_path / "episode.mp4"
    argv = [
        "evaluate",
        "--model",
        str(tmp_path / "agent.zip"),
        "--env",
        "KitchenMicrowave-v0",
        "--episodes",
        "2",
        "--video",
        str(video),
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "| m | 2 |" in out and "wrote" in out
    reader = imageio.get_reader(video)
    assert reader.get_meta_data()["codec"] == "h264"
    assert reader.count_frames() == 101  # reset + 100 env steps of the microwave task
    assert reader.get_data(0).shape == (256, 256, 3)
    assert main(["evaluate", "--model", str(tmp_path / "missing.zip"), "--env", "KitchenMicrowave-v0"]) == 2


def test_the_algorithm_of_a_saved_model_is_inferred_or_a_wrong_one_is_named(tmp_path):
    from sb3_contrib import TQC

    from sb3_skip.zoo.evaluation import infer_algo, load_agent

    TQC("MlpPolicy", "Pendulum-v1", learning_starts=0, buffer_size=100, seed=0).save(tmp_path / "agent.zip")
    assert infer_algo(tmp_path / "agent.zip") == "tqc"
    assert isinstance(load_agent(tmp_path / "agent.zip"), TQC)
    with pytest.raises(ValueError, match="not saved by --algo sac .*--algo tqc"):
        load_agent(tmp_path / "agent.zip", "sac")
