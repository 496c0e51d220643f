"""The layering of docs/architecture.md holds in the code, and its picture is the code's."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

TOOL = Path(__file__).resolve().parents[1] / "tools" / "architecture.py"


def _tool():
    spec = importlib.util.spec_from_file_location("architecture", TOOL)
    module = importlib.util.module_from_spec(spec)
    sys.modules["architecture"] = module
    spec.loader.exec_module(module)
    return module


arch = _tool()


def test_no_package_imports_a_layer_above_its_own():
    assert arch.violations() == []


def test_no_modules_import_each_other_around_a_circle():
    assert arch.module_cycles() == []


def test_the_picture_in_docs_is_drawn_from_the_code():
    text = arch.DOC.read_text()
    assert arch.section() in text, "run: .venv/bin/python tools/architecture.py --write"


def test_the_checker_finds_an_upward_import(tmp_path, monkeypatch):
    # sim importing an experiment module is a violation; the checker must say so.
    fake = tmp_path / "patrol_cli"
    (fake / "sim").mkdir(parents=True)
    (fake / "experiment").mkdir()
    (fake / "__init__.py").write_text("")
    (fake / "sim" / "__init__.py").write_text("")
    (fake / "experiment" / "__init__.py").write_text("")
    (fake / "experiment" / "tasks.py").write_text("")
    (fake / "sim" / "loop.py").write_text("def f():\n    from patrol_cli.experiment import tasks\n")
    monkeypatch.setattr(arch, "PACKAGE", fake)
    monkeypatch.setattr(arch, "REPO", tmp_path)
    assert arch.violations() == ["sim -> experiment: patrol_cli/sim/loop.py:2"]


def test_the_checker_finds_a_circle(tmp_path, monkeypatch):
    fake = tmp_path / "patrol_cli"
    (fake / "env").mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "env" / "__init__.py").write_text("")
    (fake / "env" / "a.py").write_text("from patrol_cli.env import b\n")
    (fake / "env" / "b.py").write_text("def f():\n    from patrol_cli.env import a\n")
    monkeypatch.setattr(arch, "PACKAGE", fake)
    monkeypatch.setattr(arch, "REPO", tmp_path)
    assert arch.module_cycles() == [["patrol_cli.env.a", "patrol_cli.env.b", "patrol_cli.env.a"]]
