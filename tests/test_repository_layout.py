"""The repository's layout stays a product's: every script under benchmarks/ (the maintained benchmarks), scripts/
(tools) and experiments/ (one-question probes) is listed in its folder's README.md and still imports, and the README
at the root stays a short newcomer's guide without dated history (history belongs in CHANGELOG.md and
docs/notebook.md)."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT_FOLDERS = ("benchmarks", "scripts", "experiments")
SCRIPTS = sorted(path for folder in SCRIPT_FOLDERS for path in (ROOT / folder).rglob("*.py"))
README_MAX_LINES = 300
DATE = re.compile(r"20[0-9][0-9]-[01][0-9]-")


def _id(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def test_every_script_folder_has_scripts_and_a_readme():
    for folder in SCRIPT_FOLDERS:
        assert (ROOT / folder / "README.md").is_file(), f"{folder}/README.md is missing"
        assert any(path.parts[len(ROOT.parts)] == folder for path in SCRIPTS), f"{folder}/ holds no script"


@pytest.mark.parametrize("path", SCRIPTS, ids=_id)
def test_script_is_listed_in_its_folder_readme(path: Path):
    folder = ROOT / path.relative_to(ROOT).parts[0]
    readme = (folder / "README.md").read_text(encoding="utf-8")
    assert path.name in readme, f"{_id(path)} is not listed in {folder.name}/README.md"


@pytest.mark.parametrize("path", SCRIPTS, ids=_id)
def test_script_imports(path: Path, monkeypatch):
    # Imported under its own module name, not __main__, so its main() does not run.
    name = "_layout_" + "_".join(path.relative_to(ROOT).with_suffix("").parts)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, name, module)  # dataclasses and pickling look their module up here
    spec.loader.exec_module(module)
    assert module.__name__ != "__main__"
    assert callable(getattr(module, "main", None)), f"{_id(path)} has no main()"


def test_readme_is_short_and_undated():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines, at most {README_MAX_LINES}"
    dated = [f"{i}: {line.strip()[:80]}" for i, line in enumerate(lines, 1) if DATE.search(line)]
    assert not dated, "README.md holds dates (history goes to CHANGELOG.md):\n" + "\n".join(dated)
