"""`sb3-skip evaluate`: the success table and a headless MP4 of an episode."""

import json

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


def _zoo_run_on_a_subtask_list(folder, subtasks):
    """A saved agent laid out as RL Zoo saves a KitchenTask-v0 run, with its env kwargs in args.yml."""
    import yaml

    run = folder / "sac" / "KitchenTask-v0_1"
    (run / "KitchenTask-v0").mkdir(parents=True)
    env = SkillEnv(make_kitchen_task(list(subtasks)))
    PriorSAC("PriorSACPolicy", env, seed=0, buffer_size=100, policy_kwargs=dict(net_arch=[32, 32])).save(
        run / "KitchenTask-v0.zip"
    )
    (run / "KitchenTask-v0" / "args.yml").write_text(yaml.dump({"algo": "sac", "env_kwargs": {"subtasks": list(subtasks)}}))
    config = {"env_wrapper": [{"sb3_skip.wrappers.skill_env.SkillEnv": {"skills": None}}]}
    (run / "KitchenTask-v0" / "config.yml").write_text(yaml.dump(config))
    return run / "KitchenTask-v0.zip"


@pytest.mark.slow
def test_evaluate_scores_the_subtask_list_the_run_trained_on(tmp_path, capsys):
    from sb3_skip.cli.main import main

    model = _zoo_run_on_a_subtask_list(tmp_path, ["light switch"])
    argv = ["evaluate", "--model", str(model), "--env", "KitchenTask-v0", "--episodes", "1"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "on the subtasks, in order: light switch" in out and "| light switch | 1 |" in out
    assert "microwave" not in out  # KitchenTask-v0's own default list
    # --env-kwargs overrides the run's, and a malformed item is refused by name.
    assert main([*argv, "--env-kwargs", "subtasks:['kettle','bottom burner']", "--json", str(tmp_path / "r.json")]) == 0
    assert "| kettle > bottom burner | 1 |" in capsys.readouterr().out
    written = json.loads((tmp_path / "r.json").read_text())
    assert written["subtasks_scored"] == ["kettle", "bottom burner"] and written["episodes"] == 1
    assert written["deterministic"] is False and len(written["subtasks"]) == 1
    with pytest.raises(SystemExit):
        main([*argv, "--env-kwargs", "subtasks=kettle"])
    assert "takes KEY:VALUE items" in capsys.readouterr().err
