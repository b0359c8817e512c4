"""The layering: nothing under ``trailer_env/`` imports ``agents`` (the controllers, training and
benchmark build on the environment, never the other way round).

Two checks: a scan of the source (every ``import``, also inside functions, and string imports
through ``importlib.import_module`` / ``__import__``), and importing every ``trailer_env`` module
in a fresh interpreter, after which no ``agents`` module may be loaded.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "trailer_env"
FORBIDDEN = "agents"


def _is_forbidden(module: str | None) -> bool:
    return module is not None and (module == FORBIDDEN or module.startswith(FORBIDDEN + "."))


def forbidden_imports(source: str, filename: str = "<string>") -> list[str]:
    """``"line: module"`` for every import of ``agents`` (or a submodule) in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source, filename)):
        names: list[str | None] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:  # relative: inside the package
            names = [node.module]
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            if name in ("import_module", "__import__") and isinstance(node.args[0].value, str):
                names = [node.args[0].value]
        found += [f"{node.lineno}: {n}" for n in names if _is_forbidden(n)]
    return found


@pytest.mark.parametrize(
    "source",
    [
        "import agents",
        "import numpy, agents.cli as c",
        "from agents import cli",
        "from agents.runner import run_benchmark",
        "def f():\n    if True:\n        from agents.training import train\n",
        "class C:\n    def m(self):\n        import agents.loading\n",
        "import importlib\nimportlib.import_module('agents.report')",
        "__import__('agents')",
    ],
)
def test_scan_flags_imports_of_agents(source):
    assert forbidden_imports(source)


@pytest.mark.parametrize(
    "source",
    [
        "import agentsx",
        "from agents_extra import x",
        "from . import agents",
        "from .agents import x",
        "from trailer_env import cli",
        "x = 'agents'",
        "import importlib\nimportlib.import_module('trailer_env.cli')",
    ],
)
def test_scan_ignores_other_imports(source):
    assert forbidden_imports(source) == []


def test_no_module_under_trailer_env_imports_agents():
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 10 and PACKAGE / "cli.py" in files
    found = {
        str(p.relative_to(ROOT)): hits
        for p in files
        if (hits := forbidden_imports(p.read_text(encoding="utf-8"), str(p)))
    }
    assert found == {}


_LOADED_AFTER_IMPORT = textwrap.dedent(
    """
    import importlib, json, pkgutil, sys
    import trailer_env

    names = [m.name for m in pkgutil.walk_packages(trailer_env.__path__, "trailer_env.")]
    for name in names + sys.argv[1:]:
        importlib.import_module(name)
    loaded = sorted(m for m in sys.modules if m == "agents" or m.startswith("agents."))
    print(json.dumps({"imported": names, "agents_loaded": loaded}))
    """
)


def _import_everything(*extra: str) -> dict[str, list[str]]:
    """Import every ``trailer_env`` module (and ``extra``) in a fresh interpreter."""
    proc = subprocess.run(
        [sys.executable, "-c", _LOADED_AFTER_IMPORT, *extra],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout.splitlines()[-1])


def test_importing_every_trailer_env_module_loads_no_agents_module():
    res = _import_everything()
    assert {"trailer_env.cli", "trailer_env.envs.env", "trailer_env.physics.sim"} <= set(res["imported"])
    assert res["agents_loaded"] == []


def test_loaded_check_sees_agents():
    """The check above can fail: importing ``agents.cli`` as well shows up."""
    assert "agents.cli" in _import_everything("agents.cli")["agents_loaded"]
