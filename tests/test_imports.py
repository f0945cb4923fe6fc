"""The import direction of DESIGN section 1, checked on the source (ast) and at run time.

    tasks -> controllers -> uav_mj,  tasks -> uav_mj
    uav_mj never imports controllers or tasks; controllers never import mujoco, dm_control or tasks.

The one exception is the public facade `uav_mj.api` (`uav_mj.fly`), which resolves law and task names: it may
import controllers and tasks, only inside its functions, so importing uav_mj never loads them.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

FACADE = ROOT / "uav_mj" / "api.py"
FORBIDDEN = {
    "uav_mj": {"controllers", "tasks"},
    "controllers": {"mujoco", "dm_control", "tasks"},
}


def imported_roots(source: str, package: str, module_path: Path | None = None) -> set[str]:
    """Top-level names of every module a source imports: `import a.b`, `from a.b import c`, imports inside
    functions or `if TYPE_CHECKING:` blocks, relative imports (resolved to the package), and
    `importlib.import_module("...")` / `__import__("...")` with a literal name."""
    roots: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: stays inside this package
                roots.add(package)
            elif node.module:
                roots.add(node.module.split(".")[0])
        elif isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else None
            if (
                name in ("import_module", "__import__")
                and node.args
                and isinstance(node.args[0], ast.Constant)
                and isinstance(node.args[0].value, str)
            ):
                roots.add(node.args[0].value.split(".")[0])
    return roots


def python_files(package: str) -> list[Path]:
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"no Python files under {package}/"
    return files


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_never_imports_against_the_flow(package):
    violations = []
    for path in python_files(package):
        if path == FACADE:
            continue
        bad = imported_roots(path.read_text(encoding="utf-8"), package) & FORBIDDEN[package]
        violations += [f"{path.relative_to(ROOT)} imports {name}" for name in sorted(bad)]
    assert not violations, "\n".join(violations)


def test_the_checker_catches_violations():
    """The checker itself must see every form of import, or the test above could never fail."""
    cases = {
        "import controllers": "controllers",
        "import controllers.registry as r": "controllers",
        "from tasks.registry import TASKS": "tasks",
        "def f():\n    import mujoco\n": "mujoco",
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from dm_control import mujoco\n": "dm_control",
        "import importlib\nm = importlib.import_module('tasks.paper')": "tasks",
        "m = __import__('mujoco')": "mujoco",
    }
    for source, name in cases.items():
        assert name in imported_roots(source, "x"), source
    assert imported_roots("from . import potential", "controllers") == {"controllers"}
    assert imported_roots("import numpy as np\nfrom uav_mj.observation import Observation", "c") == {"numpy", "uav_mj"}


def test_importing_the_controllers_loads_no_simulator():
    """At run time too: importing every law (and their uav_mj types) pulls in neither mujoco nor dm_control."""
    code = (
        "import sys, controllers.registry, controllers.potential\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('mujoco', 'dm_control', 'tasks'))\n"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"controllers pulled in: {out.stdout.strip()}"


def test_tasks_may_import_both():
    """The allowed direction exists (so FORBIDDEN is not trivially satisfied by a broken file scan)."""
    roots = set().union(*(imported_roots(p.read_text(encoding="utf-8"), "tasks") for p in python_files("tasks")))
    assert {"controllers", "uav_mj"} <= roots
    roots = set().union(
        *(imported_roots(p.read_text(encoding="utf-8"), "controllers") for p in python_files("controllers"))
    )
    assert "uav_mj" in roots


def test_the_facade_reaches_up_only_inside_functions():
    """uav_mj.api's module level imports only uav_mj (and the standard library); `import uav_mj` loads no law."""
    tree = ast.parse(FACADE.read_text(encoding="utf-8"))
    top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert not imported_roots(ast.unparse(ast.Module(body=top, type_ignores=[])), "uav_mj") & {"controllers", "tasks"}
    assert {"controllers", "tasks"} <= imported_roots(FACADE.read_text(encoding="utf-8"), "uav_mj")
    code = (
        "import sys, uav_mj, uav_mj.api\n"
        "print(','.join(sorted(m for m in sys.modules if m.split('.')[0] in ('controllers', 'tasks', 'mujoco'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"import uav_mj pulled in: {out.stdout.strip()}"
