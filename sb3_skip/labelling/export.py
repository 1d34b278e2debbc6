"""Labels out of the stores as CSV or JSON: preference answers and trajectory labels, with annotators.

Preference rows: ``query_id, run, task, segment0, segment1, answer, label, annotator, asked_at,
answered_at, priority`` where ``answer`` is ``left`` (segment 0 preferred, label 0), ``right``
(segment 1, label 1), ``equal`` (0.5) or ``cant_tell`` (skipped, no label); times are Unix seconds.
Trajectory rows: ``episode_id, label, annotator, labelled_at, request_id, dataset``.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

from sb3_skip.feedback.labels import TrajectoryLabelStore
from sb3_skip.feedback.preference_store import PreferenceStore

#: Export kinds and formats.
KINDS = ("preferences", "trajectories")
FORMATS = ("csv", "json")
#: Column order of each kind.
COLUMNS = {
    "preferences": [
        "query_id",
        "run",
        "task",
        "segment0",
        "segment1",
        "answer",
        "label",
        "annotator",
        "asked_at",
        "answered_at",
        "priority",
    ],
    "trajectories": ["episode_id", "label", "annotator", "labelled_at", "request_id", "dataset"],
}
#: Answer names of the stored labels (None: skipped).
ANSWER_NAMES = {0.0: "left", 1.0: "right", 0.5: "equal", None: "cant_tell"}


def label_rows(store_path: str | os.PathLike, kind: str) -> list[dict[str, Any]]:
    """The rows of one kind (see the module docstring), oldest answer first."""
    if kind == "preferences":
        rows = PreferenceStore(store_path).answer_rows()
        for row in rows:
            row["answer"] = ANSWER_NAMES[row["label"]]
        return [{column: row[column] for column in COLUMNS[kind]} for row in rows]
    if kind == "trajectories":
        return [{column: row[column] for column in COLUMNS[kind]} for row in TrajectoryLabelStore(store_path).rows()]
    raise ValueError(f"The export kind must be one of {list(KINDS)}, got {kind!r}.")


def render_export(store_path: str | os.PathLike, kind: str, fmt: str) -> str:
    """One kind's labels as CSV (header row first) or JSON (a list of objects)."""
    if fmt not in FORMATS:
        raise ValueError(f"The export format must be one of {list(FORMATS)}, got {fmt!r}.")
    rows = label_rows(store_path, kind)
    if fmt == "json":
        return json.dumps(rows, indent=1)
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=COLUMNS[kind], lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def export_labels(store_path: str | os.PathLike, out: str | os.PathLike, kind: str | None = None) -> dict[str, int]:
    """Write labels to ``out``; the format follows its suffix (``.csv`` or ``.json``).

    A ``.json`` file without ``kind`` holds both kinds (``{"preferences": [...], "trajectories": [...]}``);
    a ``.csv`` file holds one kind (default ``preferences``).

    :return: rows written per kind
    """
    out = Path(out)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(f"The export file must end in .csv or .json, got {out.name}.")
    if not Path(store_path).is_file():
        raise FileNotFoundError(f"No label store at {store_path}.")
    out.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "json" and kind is None:
        data = {k: label_rows(store_path, k) for k in KINDS}
        text, counts = json.dumps(data, indent=1), {k: len(v) for k, v in data.items()}
    else:
        kind = kind or "preferences"
        text, counts = render_export(store_path, kind, fmt), {kind: len(label_rows(store_path, kind))}
    temporary = out.with_name(f".{out.name}.tmp")
    temporary.write_text(text, encoding="utf-8")
    os.replace(temporary, out)
    return counts
