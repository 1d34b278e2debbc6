"""Atomic file writes: a reader (another process, a resumed run) never sees a half-written file.

The content goes to a temporary file in the target's folder, is flushed to disk, and the
temporary file is renamed over the target with :func:`os.replace` (atomic on POSIX and Windows).
Human labels, datasets' metadata, checkpoints and benchmark results are all written this way.
:func:`torch_load` reads back the files the project writes with :func:`atomic_torch_save`.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_torch_save", "atomic_write", "atomic_write_bytes", "torch_load"]


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], Any]) -> Path:
    """Call ``write(f)`` on a temporary binary file, then atomically put it at ``path``.

    :param path: the target file; its folder is created if missing
    :param write: writes the whole content to the open file it gets
    :return: the path written
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        # mkstemp creates the file 0600; give it the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_bytes(data: bytes, path: str | os.PathLike) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return atomic_write(path, lambda f: f.write(data))


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> Path:
    """``torch.save`` that never leaves a truncated file at ``path``."""
    import torch as th

    return atomic_write(path, lambda f: th.save(obj, f))


def torch_load(path: str | os.PathLike) -> Any:
    """Load a file written by :func:`atomic_torch_save` (our own files: numpy arrays allowed)."""
    import torch as th

    return th.load(path, map_location="cpu", weights_only=False)
