"""The skill model shipped with the package, so skill envs work without running extraction."""

from __future__ import annotations

from pathlib import Path

#: Folder of the packaged skill checkpoint and the note of the command that made it.
ASSETS = Path(__file__).resolve().parent.parent / "assets"
#: The embedded default: SkiP weighting on the default collected dataset, the prior refitted on
#: chained-order demonstrations (``skills-skip-default.md`` beside it: how it was made).
DEFAULT_SKILLS = ASSETS / "skills-skip-default.pt"


def default_skills_path() -> Path:
    """Path of the embedded default skill checkpoint.

    :raises FileNotFoundError: if the package was installed without its assets
    """
    if not DEFAULT_SKILLS.is_file():
        raise FileNotFoundError(
            f"The embedded skill checkpoint {DEFAULT_SKILLS} is missing (package installed without its data?); "
            "pass a checkpoint made by `sb3-skip extract` instead."
        )
    return DEFAULT_SKILLS
