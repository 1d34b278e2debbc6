"""sb3_skip.common: atomic writes and the lazy package exports."""

import subprocess
import sys
import types

import numpy as np
import pytest

from sb3_skip.common.atomic import atomic_torch_save, atomic_write_bytes, torch_load
from sb3_skip.common.lazy import lazy_getattr


def test_atomic_writes_leave_only_the_target(tmp_path):
    path = atomic_write_bytes(b"abc", tmp_path / "sub" / "f.bin")
    assert path.read_bytes() == b"abc" and [p.name for p in path.parent.iterdir()] == ["f.bin"]
    atomic_torch_save({"x": np.arange(3)}, tmp_path / "state.pt")
    assert np.array_equal(torch_load(tmp_path / "state.pt")["x"], np.arange(3))


def test_a_lazy_name_is_imported_on_first_access_and_then_cached(monkeypatch):
    package = types.ModuleType("fake_package")
    monkeypatch.setitem(sys.modules, "fake_package", package)
    package.__getattr__ = lazy_getattr("fake_package", {"sqrt": "math"})
    import math

    assert package.sqrt is math.sqrt and package.__dict__["sqrt"] is math.sqrt
    with pytest.raises(AttributeError, match="module 'fake_package' has no attribute 'cos'"):
        package.cos  # noqa: B018


def test_the_packages_lazy_exports_resolve_without_loading_torch_first():
    code = (
        "import sys, sb3_skip, sb3_skip.preferences; assert 'torch' not in sys.modules; "
        "from sb3_skip.preferences import PreferenceStore, Segment; from sb3_skip import SkillEnv; print('ok')"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
