"""Atomic writes and loads of the preference code's own files (see :mod:`sb3_skip.atomic`)."""

from __future__ import annotations

import os
from typing import Any

import torch as th

from sb3_skip.atomic import atomic_torch_save, atomic_write_bytes

__all__ = ["atomic_torch_save", "atomic_write_bytes", "torch_load"]


def torch_load(path: str | os.PathLike) -> Any:
    """Load a file written by :func:`atomic_torch_save` (our own files: numpy arrays allowed)."""
    return th.load(path, map_location="cpu", weights_only=False)
