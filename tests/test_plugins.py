"""simnav.plugins: the lookup rules the agent and perception plug-in points share."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from simnav import plugins
from simnav.errors import ConfigError

KEY = "x.plugin"


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, expected", [
    ("pkg.mod:build", True), ("path/to/file.py", True), ("file.py:make", True), ("/abs/p.py", True),
    ("oracle", False), ("stereovoxelnet", False), ("pkg.mod", False), ("", False),
])
def test_what_counts_as_a_plugin_spec(text, expected):
    assert plugins.is_plugin_spec(text) is expected


def test_a_file_loads_once_per_resolved_path(tmp_path, monkeypatch):
    write(tmp_path / "a" / "mine.py", "COUNT = []\nCOUNT.append(1)\ndef build(cfg):\n    return cfg\n")
    write(tmp_path / "b" / "mine.py", "def build(cfg):\n    return 'b'\n")
    monkeypatch.chdir(tmp_path)
    first = plugins.find_callable("a/mine.py:build", KEY, "build")
    assert plugins.find_callable(str(tmp_path / "a" / "mine.py"), KEY, "build") is first  # same file: loaded once
    assert sys.modules[first.__module__].COUNT == [1]
    assert plugins.find_callable("b/mine.py", KEY, "build")(None) == "b"  # same name, another file: no clash
    with pytest.raises(ConfigError, match=r"^x.plugin: 'a/mine.py:nope': a/mine.py has no callable 'nope'$"):
        plugins.find_callable("a/mine.py:nope", KEY, "build")
    with pytest.raises(ConfigError, match="no such file"):
        plugins.find_callable("c/missing.py", KEY, "build")


def test_a_module_comes_from_sys_path_else_from_the_current_directory(tmp_path, monkeypatch):
    write(tmp_path / "mypkg_for_test" / "backend.py", "def build(cfg):\n    return 'local'\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    # Not importable (the console script's sys.path lacks the current directory): found as ./mypkg_for_test/backend.py.
    assert plugins.find_callable("mypkg_for_test.backend:build", KEY, "build")(None) == "local"
    # Importable from sys.path: imported as a module.
    assert plugins.find_callable("simnav.plugins:is_plugin_spec", KEY, "build") is plugins.is_plugin_spec
    with pytest.raises(ConfigError,
                       match=r"^x.plugin: cannot import 'no_such_pkg.mod' for thing 'no_such_pkg.mod:f'; hint$"):
        plugins.find_callable("no_such_pkg.mod:f", KEY, "build", "thing ", "; hint")
    with pytest.raises(ConfigError, match="expected package.module:callable"):
        plugins.find_callable("simnav.plugins:", KEY, "build")


def test_a_missing_import_inside_the_plugin_is_not_reported_as_a_missing_plugin(tmp_path, monkeypatch):
    write(tmp_path / "brokenpkg_for_test" / "__init__.py", "import no_such_dependency_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ModuleNotFoundError, match="no_such_dependency_xyz"):
        plugins.find_callable("brokenpkg_for_test:build", KEY, "build")
