"""The results store of a benchmark: one folder per run, a run counts as finished only when its
``result.json`` exists (written atomically, last).

A later ``sb3-skip benchmark`` with the same ``--out`` skips finished runs; a run folder without a
result (the process was killed, the machine went down) is removed and the run starts again from
scratch, so no half-written zoo folder is ever mixed into the results. A finished run asked for again
with more env steps is continued from its final model (``sb3-skip train -i``); it stays finished at
its old budget until the continuation finishes.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

from sb3_skip.benchmark.grid import RunSpec, check_run_id
from sb3_skip.common.atomic import atomic_write_bytes

RESULT_FILE = "result.json"
SPEC_FILE = "spec.json"
#: What a store keeps out of version control: each run's zoo folder (models, replay buffer) and full log;
#: the runner copies the small files analysis needs beside ``result.json`` (``runner.keep_small_files``).
GITIGNORE = """# A run's zoo folder (models, replay state) and full log stay out; its result.json, spec.json and final
# evaluations are kept, with the monitor, evaluations, sessions, logged scalars and log tail copied beside them.
runs/*/zoo/
runs/*/train.log
"""


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically (temporary file, fsync, rename)."""
    atomic_write_bytes((json.dumps(data, indent=1, sort_keys=True) + "\n").encode(), path)


class ResultsStore:
    """Run folders under ``<root>/runs/<run_id>/``.

    :param root: the benchmark's output folder (``--out``)
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.runs_dir = self.root / "runs"
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        if not (self.root / ".gitignore").exists():
            atomic_write_bytes(GITIGNORE.encode(), self.root / ".gitignore")

    def run_dir(self, run_id: str) -> Path:
        return self.runs_dir / check_run_id(run_id)

    def finished_spec(self, run_id: str) -> RunSpec | None:
        """The settings of the finished run ``run_id`` here, or None when it is not finished."""
        path = self.run_dir(run_id) / RESULT_FILE
        if not path.is_file():
            return None
        with open(path) as f:
            # A spec stored before a field existed reads with that field's default.
            return RunSpec.from_dict(json.load(f)["spec"])

    def extends(self, spec: RunSpec) -> RunSpec | None:
        """The finished run that ``spec`` continues: same settings but fewer env steps (else None)."""
        stored = self.finished_spec(spec.run_id)
        return stored if stored is not None and _continued_by(stored, spec) else None

    def is_finished(self, spec: RunSpec) -> bool:
        """Whether the run is finished here; a finished run with other settings is an error, not a match.

        A finished run with the same settings and fewer env steps is not finished: it is continued
        (:meth:`extends`).
        """
        stored_spec = self.finished_spec(spec.run_id)
        if stored_spec is None or _continued_by(stored_spec, spec):
            return False
        stored = stored_spec.to_dict()
        if stored != spec.to_dict():
            changed = {k: (stored.get(k), v) for k, v in spec.to_dict().items() if stored.get(k) != v}
            raise ValueError(
                f"Run {spec.run_id} in {self.root} was made with other settings "
                f"({', '.join(f'{k}: {a} there, {b} now' for k, (a, b) in changed.items())}); "
                "use another --out, or the same profile and options."
            )
        return True

    def start(self, spec: RunSpec) -> Path:
        """A clean folder for a run that is not finished (leftovers of a killed attempt are removed)."""
        folder = self.run_dir(spec.run_id)
        if (folder / RESULT_FILE).is_file():
            raise FileExistsError(f"Run {spec.run_id} is already finished in {folder}.")
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        write_json(folder / SPEC_FILE, spec.to_dict())
        return folder

    def finish(self, spec: RunSpec, result: dict[str, Any]) -> None:
        """Mark a run finished with its result (the last write of a run)."""
        write_json(self.run_dir(spec.run_id) / RESULT_FILE, {"spec": spec.to_dict(), **result})

    def results(self) -> list[dict[str, Any]]:
        """Every finished run's result, in run-id order."""
        out = []
        for path in sorted(self.runs_dir.glob(f"*/{RESULT_FILE}")):
            with open(path) as f:
                out.append(json.load(f))
        return out


def _continued_by(stored: RunSpec, spec: RunSpec) -> bool:
    """Whether ``spec`` is the finished run ``stored`` with a larger budget (a continuation)."""
    return stored.env_steps < spec.env_steps and replace(stored, env_steps=spec.env_steps) == spec
