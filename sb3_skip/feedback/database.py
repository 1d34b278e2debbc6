"""The base of the project's SQLite stores (trajectory labels, preference queries and answers).

Every write is one transaction that is on disk when it returns (``synchronous=FULL``), so an
acknowledged human label survives a killed process or a power cut; WAL lets a labelling app and
a trainer read and write the same file at once.
"""

from __future__ import annotations

import os
import sqlite3
from contextlib import closing
from pathlib import Path


class SQLiteStore:
    """A store in one SQLite file, its tables created from :attr:`SCHEMA` on first use.

    :param path: the database file (created with its folder if missing)
    """

    #: ``CREATE TABLE IF NOT EXISTS ...`` statements of the store's tables.
    SCHEMA = ""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with closing(self._connect()) as db, db:
            db.execute("PRAGMA journal_mode=WAL")
            db.executescript(self.SCHEMA)

    def _connect(self) -> sqlite3.Connection:
        db = sqlite3.connect(self.path, timeout=30)
        db.execute("PRAGMA synchronous=FULL")
        db.execute("PRAGMA foreign_keys=ON")
        return db
