"""Lazy exports of a package: public names imported from their modules on first access (PEP 562).

A package's ``__init__`` stays light (``import sb3_skip`` and ``import sb3_skip.preferences`` load
no torch) and still offers ``from sb3_skip import PriorSAC``.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any


def lazy_getattr(package: str, names: dict[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` that imports each of ``names`` from its module when first asked for.

    The value is then cached in the package's namespace, so later lookups do not reach here::

        __getattr__ = lazy_getattr(__name__, {"PriorSAC": "sb3_skip.algos"})

    :param package: the package's ``__name__``
    :param names: public name -> the module that holds it
    :return: the ``__getattr__`` to assign in the package
    """

    def __getattr__(name: str) -> Any:
        if name in names:
            value = getattr(importlib.import_module(names[name]), name)
            setattr(sys.modules[package], name, value)
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
