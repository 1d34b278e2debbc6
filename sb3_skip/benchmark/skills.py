"""The skill checkpoints a grid needs: found in a folder, or extracted there from the dataset.

``skills-skip.pt`` falls back to the embedded default when no dataset is given (SkiP-weighted skills
extracted from the default collected dataset with the extraction defaults, their prior refitted on
chained-order demonstrations; ``sb3_skip/assets/skills-skip-default.md`` has the commands). Given a
dataset, it is extracted from that dataset alone, like the others: each is made with ``sb3-skip
extract`` once and reused by every later run and invocation (extraction resumes itself if interrupted).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

#: ``sb3-skip extract`` options per skill key (see README, "Skill extraction").
EXTRACT_ARGS: dict[str, list[str]] = {
    "skip": ["--weighting", "skip"],
    "none": ["--weighting", "none"],
    "oracle": ["--expert-only", "--weighting", "none"],
    "flat": ["--model", "flat", "--expert-only", "--weighting", "none"],
}


def checkpoint_path(skills_dir: str | Path, key: str) -> Path:
    return Path(skills_dir) / f"skills-{key}.pt"


def prepare_skills(
    keys: Iterable[str],
    skills_dir: str | Path,
    dataset: str | None,
    report: Callable[[str], None] = print,
    command: list[str] | None = None,
) -> dict[str, str | None]:
    """Checkpoint path per skill key, extracting the missing ones (collecting the dataset first if needed).

    :param keys: skill keys the grid's methods use
    :param skills_dir: where ``skills-<key>.pt`` are looked for and written
    :param dataset: the offline dataset folder to extract from (collected there if missing)
    :param command: executable prefix of ``sb3-skip`` (tests)
    :return: key -> path (None: the embedded default skills)
    """
    prefix = command or [sys.executable, "-m", "sb3_skip.cli.main"]
    env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "2")}
    paths: dict[str, str | None] = {}
    for key in sorted(set(keys)):
        if key not in EXTRACT_ARGS:
            raise ValueError(f"Unknown skill key {key!r}; valid: {sorted(EXTRACT_ARGS)}.")
        path = checkpoint_path(skills_dir, key)
        if path.is_file():
            paths[key] = str(path.resolve())
            continue
        if key == "skip" and dataset is None:
            paths[key] = None  # the embedded default
            continue
        if dataset is None:
            raise ValueError(
                f"No {path}: pass --dataset DIR so the benchmark can extract it, or make it with "
                f"`sb3-skip extract --dataset DIR --out {path} {' '.join(EXTRACT_ARGS[key])}`."
            )
        if not Path(dataset).exists():
            report(f"benchmark: collecting the offline dataset at {dataset} (sb3-skip collect)")
            subprocess.run([*prefix, "collect", "--out", str(dataset)], check=True, env=env)
        report(f"benchmark: extracting {path} ({' '.join(EXTRACT_ARGS[key])})")
        subprocess.run(
            [*prefix, "extract", "--dataset", str(dataset), "--out", str(path), *EXTRACT_ARGS[key]], check=True, env=env
        )
        paths[key] = str(path.resolve())
    return paths
