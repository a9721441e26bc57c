"""The package's floors: every import (top-level or inside a function) goes down or sideways on
the same floor, never up, and the module import graph has no cycle (docs/architecture.md)."""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "design"

# floor of each part of the package, bottom to top; a module may import from its own floor or
# below. multibody (pydrake) sits above simulation (it plugs the Drake model into its engine).
FLOORS = {
    "design.errors": 0, "design.io": 0, "design.rig": 0, "design.numerics": 0,
    "design.formulas": 0,
    "design.checkpoint": 0, "design.vcs": 0,
    "design._buildinfo": 0,  # the wheel's build step (setuptools); never imported at run time
    "design.physics": 1,
    "design.simulation": 2,
    "design.multibody": 2.5,
    "design.study": 3,
    "design.report": 4,
    "design.commands": 5, "design.cli": 5, "design.bench": 5, "design.__main__": 5,
    "design": 6,  # the package's lazy facade (design/__init__.py)
}


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def floor(mod: str) -> float:
    best = None
    for prefix, f in FLOORS.items():
        if mod == prefix or mod.startswith(prefix + "."):
            if best is None or len(prefix) > len(best[0]):
                best = (prefix, f)
    if best is None:
        raise AssertionError(f"{mod} is on no floor: add it to FLOORS and docs/architecture.md")
    return best[1]


def imports(path: Path) -> set[str]:
    """The design.* modules a file imports, anywhere in it (function bodies included)."""
    name = module_name(path)
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "design"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "design":
                continue
            for a in node.names:  # `from . import x` may import a submodule x
                sub = f"{mod}.{a.name}"
                out.add(sub if (PACKAGE.parent / (sub.replace(".", "/") + ".py")).exists()
                        or (PACKAGE.parent / sub.replace(".", "/")).is_dir() else mod)
    return out - {name}


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


@functools.cache
def graph() -> dict[str, set[str]]:
    """Module -> the design.* modules it imports (parsed on first use, not at collection:
    each test worker collects this file)."""
    return {m: imports(p) for m, p in MODULES.items()}


def test_every_module_is_on_a_floor():
    for m in MODULES:
        floor(m)


@pytest.mark.parametrize("mod", sorted(MODULES))
def test_no_upward_import(mod):
    up = [t for t in graph()[mod] if t != "design" and floor(t) > floor(mod)]
    assert not up, f"{mod} (floor {floor(mod)}) imports upward: {up}"


def test_no_import_cycle():
    # depth-first search for a back edge among the package's modules (the facade aside)
    edges = {m: {t for t in ts if t in graph() and t != "design"} for m, ts in graph().items()
             if m != "design"}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in sorted(edges.get(m, ())):
            if state.get(t) == 1:
                cycle = stack[stack.index(t):] + [t]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m)


def test_the_check_sees_function_level_and_relative_imports(tmp_path):
    # the checker itself: an import inside a function, relative, is found
    src = PACKAGE / "physics" / "response.py"
    assert "design.physics.floquet" in graph()["design.physics.response"]
    assert "design.multibody.sweep" in graph()["design.study.verify"]  # inside verify_rig
    assert src.exists()


def test_physics_and_simulation_never_import_pydrake():
    for m, p in MODULES.items():
        if floor(m) <= 2:
            text = p.read_text()
            assert "pydrake" not in {n.split(".")[0] for n in _all_imported_names(text)}, m


def _all_imported_names(text: str) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.add(node.module)
    return out


def test_the_command_line_parser_loads_without_scipy_optimize_or_matplotlib():
    """`isola-rig --help`, `--version` and every one-line bad-input message are answered by
    the parser before any command runs: building it imports no numerical machinery (scipy's
    optimize and linalg, matplotlib, pydrake), which would double the time they take (0.8 s
    against 0.4 s on this machine, most of it scipy.optimize pulled in by a module-level
    import of brentq)."""
    import subprocess
    import sys

    code = ("import sys; from design.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('scipy.optimize', 'scipy.linalg', 'matplotlib', "
            "'pydrake') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert out.strip() == "[]"
