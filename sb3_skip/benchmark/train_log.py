"""The scalars SB3's stdout logger prints in a training log, as rows (one per printed table).

SB3's ``human`` output format prints each dump as a table of ``| section/ | |`` and ``|    key | value |``
lines between dashed rules. A results store keeps a run's full log out of version control; these rows
(alpha, the divergence, the losses, the teacher's counts, by ``time/total_timesteps``) are what analysis
needs of it, and fit a small CSV.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Iterable
from pathlib import Path

_RULE = re.compile(r"^-{8,}$")
_ROW = re.compile(r"^\|\s*(\S+?)\s*\|\s*(\S*)\s*\|$")


def log_tables(lines: Iterable[str]) -> list[dict[str, float]]:
    """Every table SB3 printed in ``lines``, as ``{"section/key": value}`` (numeric values only).

    :param lines: a training log's lines (other output between the tables is skipped)
    """
    tables: list[dict[str, float]] = []
    current: dict[str, float] | None = None
    section = ""
    for raw in lines:
        line = raw.strip()
        if _RULE.match(line):
            if current:  # the closing rule of a table
                tables.append(current)
                current = None
            else:
                current, section = {}, ""
            continue
        if current is None:
            continue
        match = _ROW.match(line)
        if match is None:
            current = None  # not a table after all
            continue
        key, value = match.groups()
        if key.endswith("/") and not value:
            section = key
            continue
        try:
            current[section + key] = float(value)
        except ValueError:
            pass
    return tables


def write_log_scalars(lines: Iterable[str], out: Path) -> int:
    """Write the tables in a log's ``lines`` to the CSV ``out``, one row per table, columns in first-seen order.

    :return: the number of rows written (0: no table, and no file is written)
    """
    tables = log_tables(lines)
    if not tables:
        return 0
    columns: dict[str, None] = {}
    for table in tables:
        columns.update(dict.fromkeys(table))
    with open(out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns))
        writer.writeheader()
        writer.writerows(tables)
    return len(tables)
