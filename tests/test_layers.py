"""The house's floor plan, enforced: which package may import which.

Data flows one way, spec -> modelgen -> generated/ -> planner -> climb (CLI, API). Inside
planner the sub-packages are layers; a module imports from its own sub-package and from
layers of a lower rank, never from a higher one nor from a sibling of the same rank. The table
below is the one place the order is written (planner/__init__.py describes it in words).

Every import statement is read from the source (ast), top-level and inside functions, absolute
and relative, so a lazy import inside a function cannot hide an upward dependency.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: planner's sub-packages and their rank (lower = closer to generated/)
PLANNER_LAYERS = {
    "sim": 0,
    "analysis": 1, "dtar": 1, "export": 1,
    "planning": 2, "optimize": 2,
    "figures": 3,
}
#: modelgen modules planner may use: numeric models that no spec derives and that never import sympy
PLANNER_MAY_IMPORT_FROM_MODELGEN = {"climb.modelgen.dtar"}
#: source folder -> import package
PACKAGES = {"modelgen": "climb.modelgen", "planner": "climb.planner", "climb": "climb"}


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    parts[0] = PACKAGES[parts[0]]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(source: str, module: str, is_package: bool):
    """(line, imported module) of every import in `source`, relative ones resolved; for
    `from X import name` both X and X.name are candidates (name may be a sub-module)."""
    package = module if is_package else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.append((node.lineno, target))
            out += [(node.lineno, f"{target}.{a.name}") for a in node.names if a.name != "*"]
    return out


def violations(module: str, imported: str):
    """Why `module` may not import `imported` (None when it may)."""
    if not imported.startswith("climb") and imported.split(".")[0] != "sympy":
        return None
    if module.startswith("climb.modelgen"):
        if imported.startswith(("climb.planner", "climb.cli", "climb.api", "climb.bench", "climb.mainjob")):
            return "modelgen imports nothing above it (planner, the CLI, the API)"
        return None
    if module.startswith("climb.planner"):
        if imported.split(".")[0] == "sympy":
            return "planner never imports sympy"
        if imported.startswith("climb.modelgen"):
            if imported == "climb.modelgen":    # `from climb.modelgen import X`: X is checked on its own
                return None
            if any(imported == m or imported.startswith(m + ".") for m in PLANNER_MAY_IMPORT_FROM_MODELGEN):
                return None
            return f"planner reads generated/, not modelgen (allowed: {sorted(PLANNER_MAY_IMPORT_FROM_MODELGEN)})"
        if imported.startswith("climb.planner."):
            mine = module.split(".")[2] if module.count(".") >= 2 else None
            theirs = imported.split(".")[2]
            if mine is None or theirs not in PLANNER_LAYERS or theirs == mine:
                return None
            if mine not in PLANNER_LAYERS:
                return f"planner.{mine} is not in the layer table"
            if PLANNER_LAYERS[theirs] >= PLANNER_LAYERS[mine]:
                return (f"planner.{mine} (rank {PLANNER_LAYERS[mine]}) may not import planner.{theirs} "
                        f"(rank {PLANNER_LAYERS[theirs]})")
            return None
        if imported.startswith("climb.") or imported == "climb":
            if imported in ("climb", "climb.planner", "climb.generated") or imported.startswith("climb.generated"):
                return None
            return "planner imports nothing of the CLI or the API"
    return None


def source_files():
    for folder in ("modelgen", "planner", "climb"):
        yield from sorted((ROOT / folder).rglob("*.py"))


def all_violations():
    found = []
    for path in source_files():
        mod = module_name(path)
        for line, imported in imports_of(path.read_text(), mod, path.name == "__init__.py"):
            why = violations(mod, imported)
            if why:
                found.append(f"{path.relative_to(ROOT)}:{line}: imports {imported}: {why}")
    return found


def test_no_module_imports_from_a_layer_above_its_own():
    assert all_violations() == []


def test_every_planner_subpackage_is_in_the_layer_table():
    subs = {p.name for p in (ROOT / "planner").iterdir() if (p / "__init__.py").exists()}
    assert subs <= set(PLANNER_LAYERS), subs - set(PLANNER_LAYERS)
    # each says what it holds and what it may import
    for s in subs:
        doc = ast.get_docstring(ast.parse((ROOT / "planner" / s / "__init__.py").read_text()))
        assert doc and "mports" in doc, s


@pytest.mark.parametrize("module,source,expected", [
    # an upward import inside planner, top-level and lazy, absolute and relative
    ("climb.planner.sim.poincare", "from ..figures.style import plt", "rank 0) may not import planner.figures"),
    ("climb.planner.sim.poincare", "def f():\n    from climb.planner.planning import graph", "planner.planning"),
    ("climb.planner.analysis.sweep", "from ..dtar import maps", "rank 1) may not import planner.dtar"),
    ("climb.planner.planning.graph", "import climb.planner.figures.planning", "may not import planner.figures"),
    ("climb.planner.sim.model", "import sympy as sp", "never imports sympy"),
    ("climb.planner.sim.model", "from climb.modelgen import spec", "not modelgen"),
    ("climb.planner.sim.model", "from climb.cli import main", "CLI"),
    ("climb.modelgen.audit", "from climb.planner.dtar import maps", "modelgen imports nothing above"),
    ("climb.modelgen.emit", "def f():\n    import climb.planner.sim.model", "modelgen imports nothing above"),
])
def test_the_check_catches_an_upward_import(module, source, expected):
    pkg = module.endswith("__init__")
    found = [violations(module, imp) for _l, imp in imports_of(source, module, pkg)]
    found = [w for w in found if w]
    assert found and any(expected in w for w in found), found


@pytest.mark.parametrize("module,source", [
    ("climb.planner.figures.gallery.dsac", "from ...analysis.continuation import continue_branch"),
    ("climb.planner.planning.graph", "from ..sim.batch import batch_map"),
    ("climb.planner.dtar.maps", "from climb.modelgen.dtar import analyse"),
    ("climb.planner.sim.engine", "from . import hybrid"),
])
def test_the_check_allows_downward_and_sibling_module_imports(module, source):
    assert [w for _l, imp in imports_of(source, module, False) if (w := violations(module, imp))] == []


def test_importing_all_of_planner_loads_no_sympy():
    mods = sorted(module_name(p) for p in (ROOT / "planner").rglob("*.py"))
    code = ("import importlib, sys\n"
            f"for m in {mods!r}:\n    importlib.import_module(m)\n"
            "print('sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_no_source_file_is_over_600_lines():
    """Rooms a newcomer can read: every Python file of the packages, the tests and the
    benchmarks stays under 600 lines (the C templates are exempt)."""
    long = []
    for folder in ("modelgen", "planner", "climb", "tests", "benchmarks"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            n = len(path.read_text().splitlines())
            if n > 600:
                long.append(f"{path.relative_to(ROOT)}: {n} lines")
    assert long == []
