"""The sb3-skip command line: help, version, collect's arguments, user errors as 'error:' with exit code 2."""

import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from sb3_skip.cli.main import main
from sb3_skip.data.dataset import write_dataset
from sb3_skip.envs.episode import EpisodeRecord

DEFAULTS = {
    "n_expert": 601,
    "n_random": 601,
    "out": "data/kitchen-noisy-v0",
    "workers": 2,
    "seed": 0,
    "overwrite": False,
    "ordering": "uniform",
    "pace": "steady",
}


def _tiny_record(source: str) -> EpisodeRecord:
    rng = np.random.default_rng(0)
    return EpisodeRecord(
        observations=rng.normal(size=(3, 59)),
        actions=np.zeros((2, 9)),
        rewards=np.zeros(2),
        qpos=rng.normal(size=(3, 30)),
        qvel=np.zeros((3, 29)),
        source=source,
    )


@pytest.fixture
def fake_collect(monkeypatch, tmp_path):
    """Stand-in for sb3_skip.data.collect: records its arguments and writes a two-episode dataset."""
    calls = []

    def collect_dataset(*, demo_noise=None, **kwargs):
        calls.append(kwargs | ({} if demo_noise is None else {"demo_noise": demo_noise}))
        records = [_tiny_record("expert"), _tiny_record("random")]
        return write_dataset(records, kwargs["out"], overwrite=kwargs["overwrite"], extra_metadata={"seed": kwargs["seed"]})

    module = types.ModuleType("sb3_skip.data.collect")
    module.collect_dataset = collect_dataset
    monkeypatch.setitem(sys.modules, "sb3_skip.data.collect", module)
    monkeypatch.chdir(tmp_path)
    return calls


def test_help_lists_the_subcommands(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    assert "collect" in capsys.readouterr().out


def test_collect_help_shows_options_and_defaults(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["collect", "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for option in ("--expert", "--random", "--out", "--workers", "--seed", "--ordering", "--overwrite", "data/kitchen-noisy-v0"):
        assert option in out


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == "sb3-skip 0.1.0"


def test_no_subcommand_is_a_usage_error(capsys):
    assert main([]) == 2
    assert "usage:" in capsys.readouterr().err


def test_collect_defaults_and_summary(fake_collect, capsys):
    assert main(["collect"]) == 0
    assert fake_collect == [DEFAULTS]
    assert capsys.readouterr().out.strip() == "wrote data/kitchen-noisy-v0: 2 episodes (1 expert, 1 random), 4 steps"
    assert (Path("data") / "kitchen-noisy-v0" / "data" / "metadata.json").is_file()


def test_collect_forwards_its_arguments(fake_collect):
    argv = ["collect", "--expert", "3", "--random", "4", "--out", "d/x-v1", "--workers", "1", "--seed", "7", "--overwrite"]
    assert main(argv) == 0
    assert fake_collect == [
        dict(n_expert=3, n_random=4, out="d/x-v1", workers=1, seed=7, overwrite=True, ordering="uniform", pace="steady")
    ]
    assert main(["collect", "--out", "d/y-v1", "--demo-noise", "0.03", "--ordering", "chained"]) == 0
    assert fake_collect[-1]["demo_noise"] == 0.03 and fake_collect[-1]["ordering"] == "chained"
    # The CLI spells the orderings and paces out (importing the experts would slow --help): every one is accepted.
    from sb3_skip.experts import SUBTASK_ORDERINGS
    from sb3_skip.experts.motion import PACES

    for i, pace in enumerate(PACES):
        assert main(["collect", "--out", f"d/p{i}-v1", "--pace", pace]) == 0
        assert fake_collect[-1]["pace"] == pace

    for i, ordering in enumerate(SUBTASK_ORDERINGS):
        assert main(["collect", "--out", f"d/o{i}-v1", "--ordering", ordering]) == 0
        assert fake_collect[-1]["ordering"] == ordering


def test_existing_output_is_an_error_without_overwrite(fake_collect, capsys):
    assert main(["collect", "--out", "data/tiny-v0"]) == 0
    capsys.readouterr()
    assert main(["collect", "--out", "data/tiny-v0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "--overwrite" in err and "Traceback" not in err
    assert main(["collect", "--out", "data/tiny-v0", "--overwrite"]) == 0


def test_bad_dataset_name_is_an_error(fake_collect, capsys):
    assert main(["collect", "--out", "data/tiny"]) == 2
    assert capsys.readouterr().err.startswith("error: The output folder name 'tiny' is not a Minari dataset id")


@pytest.mark.parametrize(
    "argv",
    [
        ["collect", "--workers", "0"],
        ["collect", "--expert", "-1"],
        ["collect", "--seed", "x"],
        ["collect", "--demo-noise", "-0.1"],
        ["collect", "--demo-noise", "nan"],
    ],
)
def test_invalid_numbers_are_rejected_by_argparse(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert "error:" in capsys.readouterr().err


@pytest.mark.slow
def test_console_script_is_installed():
    script = Path(sys.executable).parent / "sb3-skip"
    result = subprocess.run([str(script), "collect", "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "--overwrite" in result.stdout


def test_label_with_a_folder_as_store_says_which_file_to_give(tmp_path, capsys):
    from sb3_skip.cli.main import main

    assert main(["label", "--store", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
