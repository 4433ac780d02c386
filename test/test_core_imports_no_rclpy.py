"""The ROS-free part of the package never imports rclpy nor the nodes: imp_ros/core, imp_ros/sim, imp_ros/drivers,
imp_ros/paths.py and the bag modules that work without ROS (typestore, writer, reader).

Checked twice: statically (ast over every file, so a guarded or lazy import is caught too) and
dynamically (a fresh interpreter imports every module, then rclpy must not be in sys.modules,
which also catches an import pulled in through a third-party module). The file list is a glob:
a new module is checked as soon as it exists.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from imp_ros import paths

ROOT = paths.repo_root()
ROS_FREE_TREES = ("imp_ros/core", "imp_ros/sim", "imp_ros/drivers")
ROS_FREE_FILES = ("imp_ros/paths.py", "imp_ros/bag/typestore.py", "imp_ros/bag/writer.py", "imp_ros/bag/reader.py",
                  "imp_ros/bag/replay.py", "imp_ros/bag/trim.py", "imp_ros/evaluation/free_space.py")
FORBIDDEN = ("rclpy", "imp_ros.nodes")


def ros_free_files() -> list[Path]:
    """Every .py file that must stay importable without ROS (the optional bag files if present)."""
    files = {p for tree in ROS_FREE_TREES for p in (ROOT / tree).rglob("*.py")}
    files.update(ROOT / name for name in ROS_FREE_FILES if (ROOT / name).is_file())
    return sorted(files)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def is_forbidden(module: str) -> bool:
    return any(module == name or module.startswith(name + ".") for name in FORBIDDEN)


def forbidden_imports(source: str, module: str, is_package: bool = False) -> list[str]:
    """The forbidden modules that ``source`` (the text of ``module``) imports, with line numbers."""
    package = module if is_package else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                prefix = ".".join(base)
                origin = f"{prefix}.{node.module}" if node.module else prefix
            else:
                origin = node.module or ""
            targets = [origin] + [f"{origin}.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Call):
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            if name in ("import_module", "__import__") and node.args and isinstance(node.args[0], ast.Constant):
                targets = [str(node.args[0].value)]
        found += [f"line {node.lineno}: {t}" for t in targets if is_forbidden(t)]
    return found


def test_the_file_list_covers_core_sim_and_bag():
    names = {module_name(p) for p in ros_free_files()}
    for expected in (
        "imp_ros.core.scenario",
        "imp_ros.core.control.controller",
        "imp_ros.core.planning.planner",
        "imp_ros.sim.world",
        "imp_ros.sim.episode",
        "imp_ros.bag.writer",
        "imp_ros.bag.typestore",
    ):
        assert expected in names
    assert not any(is_forbidden(n) for n in names)


@pytest.mark.parametrize("path", ros_free_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_ros_free_module_has_no_rclpy_or_node_import(path: Path):
    found = forbidden_imports(path.read_text(encoding="utf-8"), module_name(path), path.name == "__init__.py")
    assert not found, f"{path.relative_to(ROOT)} imports {found}"


@pytest.mark.parametrize(
    "source",
    [
        "import rclpy",
        "import rclpy.node as rn",
        "from rclpy.qos import QoSProfile",
        "from rclpy import qos",
        "import os, rclpy",
        "def later():\n    import rclpy",
        "try:\n    import rclpy\nexcept ImportError:\n    pass",
        "from imp_ros.nodes.planner import main",
        "from imp_ros import nodes",
        "import imp_ros.nodes",
        "from ...nodes import planner",
        "import importlib\nimportlib.import_module('rclpy')",
        "__import__('rclpy.node')",
    ],
)
def test_static_check_catches_every_form_of_import(source: str):
    assert forbidden_imports(source, "imp_ros.core.control.example")


@pytest.mark.parametrize("source", ["import numpy", "from imp_ros.core import world", "from . import limits", "import rclpy_like"])
def test_static_check_accepts_allowed_imports(source: str):
    assert not forbidden_imports(source, "imp_ros.core.control.example")


_PROBE = textwrap.dedent(
    """
    import importlib, json, sys
    first = {}
    for name in json.loads(sys.argv[1]):
        importlib.import_module(name)
        for loaded in list(sys.modules):
            if loaded == 'rclpy' or loaded.startswith(('rclpy.', 'imp_ros.nodes')):
                first.setdefault(loaded, name)
    print(json.dumps({'forbidden': first, 'imported': [n for n in json.loads(sys.argv[1]) if n in sys.modules]}))
    """
)


def loaded_forbidden(modules: list[str], extra_path: Path | None = None) -> dict[str, str]:
    """Import ``modules`` in a fresh interpreter; the forbidden modules then loaded, each with the
    first of ``modules`` after whose import it appeared."""
    env = dict(os.environ)
    path_entries = [str(ROOT)] + ([str(extra_path)] if extra_path else [])
    env["PYTHONPATH"] = os.pathsep.join(path_entries + [env.get("PYTHONPATH", "")])
    result = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(modules)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 0, f"importing the ROS-free modules failed:\n{result.stderr}"
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["imported"] == modules, "every module must really be imported"
    return report["forbidden"]


def test_importing_every_ros_free_module_loads_no_rclpy():
    found = loaded_forbidden([module_name(p) for p in ros_free_files()])
    assert not found, f"loaded (by the import of): {found}"


def test_dynamic_check_catches_a_module_that_imports_rclpy(tmp_path: Path):
    (tmp_path / "sneaky_module.py").write_text("import json\nimport rclpy.node\n")
    found = loaded_forbidden(["imp_ros.core.world", "sneaky_module"], extra_path=tmp_path)
    assert found.get("rclpy") == "sneaky_module"
