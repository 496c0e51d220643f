"""numba's cache is keyed by the package's sources, so no version reuses another's code."""

from __future__ import annotations

import os
import subprocess
import sys

from patrol_cli import _numba_cache


def test_source_hash_follows_every_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")
    first = _numba_cache.source_hash(tmp_path)
    assert first == _numba_cache.source_hash(tmp_path)
    (tmp_path / "sub" / "b.py").write_text("y = 3\n")
    assert _numba_cache.source_hash(tmp_path) != first


def test_cache_dir_is_set_before_numba_loads_and_user_choice_wins(tmp_path):
    code = "import patrol_cli, numba.core.config as c, os; print(c.CACHE_DIR)"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out.startswith(str(tmp_path / "patrol" / "numba"))
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == str(tmp_path / "mine")
