"""The architecture holds: small modules and functions, layers, no import cycles.

Static checks on the source (``ast``), so they fail on the commit that breaks
a rule rather than drifting: setmem never imports pursuit, pursuit uses only
setmem's public names, no module-level import cycle inside a package.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import setmem

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("setmem", "pursuit")
#: the style guide's limits
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60


def _modules():
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def _name(path):
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _tree(path):
    return ast.parse(path.read_text(), filename=str(path))


def _top_level_imports(path):
    """Absolute names of the modules imported at module level (not inside functions)."""
    name = _name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in _tree(path).body:
        if isinstance(node, ast.If):  # `if TYPE_CHECKING:` blocks are not run
            continue
        if isinstance(node, ast.Import):
            out += [(a.name, None) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out += [(mod, a.name) for a in node.names]
    return out


def test_modules_and_functions_are_small():
    long_modules = [
        (str(p.relative_to(ROOT)), n)
        for p in _modules()
        if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES
    ]
    long_functions = []
    for p in _modules():
        for node in ast.walk(_tree(p)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long_functions.append((f"{p.relative_to(ROOT)}:{node.lineno} {node.name}", n))
    assert long_modules == []
    assert long_functions == []


def _all_imports(path):
    """Every import in the module, including those inside functions."""
    for node in ast.walk(_tree(path)):
        if isinstance(node, ast.Import):
            yield from ((a.name, None) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield from ((node.module, a.name) for a in node.names)


def test_setmem_never_imports_pursuit():
    bad = [
        (str(p.relative_to(ROOT)), m)
        for p in (ROOT / "setmem").rglob("*.py")
        for m, _ in _all_imports(p)
        if m.split(".")[0] == "pursuit"
    ]
    assert bad == []


def test_pursuit_uses_only_public_setmem_names():
    public = set(setmem.__all__)
    bad = []
    for p in (ROOT / "pursuit").rglob("*.py"):
        for mod, name in _all_imports(p):
            if mod.split(".")[0] != "setmem":
                continue
            if mod != "setmem" or (name is not None and name not in public):
                bad.append((str(p.relative_to(ROOT)), mod, name))
    assert bad == []


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_cycles(package):
    modules = {_name(p): p for p in (ROOT / package).rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        deps = set()
        for mod, item in _top_level_imports(path):
            for cand in (f"{mod}.{item}" if item else None, mod):
                if cand in modules and cand != name:
                    deps.add(cand)
                    break
        graph[name] = deps
    # a package's __init__ importing its own submodules is the normal direction, not a cycle
    for name in graph:
        graph[name] = {
            d for d in graph[name] if not name.startswith(d + ".") or modules[d].name != "__init__.py"
        }
    state, cycle = {}, []

    def visit(node, stack):
        state[node] = "open"
        for dep in sorted(graph[node]):
            if state.get(dep) == "open":
                cycle.append([*stack[stack.index(dep) :], dep] if dep in stack else [node, dep])
            elif dep not in state:
                visit(dep, [*stack, dep])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert cycle == []
