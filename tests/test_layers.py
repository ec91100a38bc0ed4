"""The import layers of cncinterp/ (issue 20), read from the source's syntax trees, not by
importing: no import cycle, and no ``_private`` name used across modules.

The import graph has an edge m -> n for every ``import cncinterp.n``, ``from cncinterp.n
import ...`` and ``from .n import ...`` in module m, at module level or inside a function (a
late import hides a cycle; it does not remove it). ``from .p import x`` where ``p.x`` is a
module is an edge to ``p.x``. Importing ``p.x`` also runs the package ``p/__init__.py``; that
implicit edge is not counted (a package importing its own submodules is not a cycle).

A private name is used across modules when module m imports ``_x`` from another cncinterp
module, or reads or calls ``obj._x`` where ``_x`` is defined (a def, a class, an assignment)
in another cncinterp module and nowhere in m. A class may use what its base class, imported
from another module, defines (``self._x``: Python's protected convention); dunders are
exempt, and so are private names of other packages (numba's, ``os._exit``).
"""

from __future__ import annotations

import ast
import functools
from dataclasses import dataclass, field
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "cncinterp"

#: Cycles left, each with its reason. Remove an entry when the cycle is gone:
#: test_allowed_cycles_are_still_there then says so.
ALLOWED_CYCLES = {
}

#: (module, private name) uses across modules that are allowed, each with its reason. Empty.
ALLOWED_PRIVATE: dict[tuple[str, str], str] = {}


def module_files(root: Path = PACKAGE) -> dict[str, Path]:
    """Dotted module name -> source file, for every module of the package at ``root``."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = (root.name, *path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


@dataclass
class _Scan:
    """What one pass over a module's syntax tree finds."""

    imports: list = field(default_factory=list)       # ast.Import / ast.ImportFrom nodes
    defined: set = field(default_factory=set)         # defs, classes, assigned names, attributes
    attributes: list = field(default_factory=list)    # (line, private name, on self/cls, bases)


@functools.cache
def _scan(path: Path) -> _Scan:
    """One walk of ``path``'s tree; each private attribute comes with the base-class names of
    the class around it (() outside a class)."""
    out = _Scan()
    stack = [(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)), ())]
    while stack:
        node, bases = stack.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            out.imports.append(node)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out.defined.add(node.name)
        elif isinstance(node, ast.ClassDef):
            out.defined.add(node.name)
            bases = tuple(b.id for b in node.bases if isinstance(b, ast.Name))
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            out.defined.add(node.id)
        elif isinstance(node, ast.Attribute):
            if isinstance(node.ctx, ast.Store):
                out.defined.add(node.attr)
            if _private(node.attr):
                own = isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")
                out.attributes.append((node.lineno, node.attr, own, bases))
        stack.extend((child, bases) for child in ast.iter_child_nodes(node))
    return out


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _imported(name: str, path: Path, node, modules) -> list[tuple[str, str | None]]:
    """(module, imported name or None) pairs for one import statement of module ``name``."""
    top = name.split(".")[0]
    if isinstance(node, ast.Import):
        return [(a.name, None) for a in node.names if a.name.split(".")[0] == top]
    if node.level:
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        base = package[: len(package) - node.level + 1]
        target = ".".join(base + (node.module.split(".") if node.module else []))
    else:
        target = node.module or ""
    if target.split(".")[0] != top:
        return []
    return [(f"{target}.{a.name}" if f"{target}.{a.name}" in modules else target, a.name)
            for a in node.names]


def imports(modules: dict[str, Path]) -> dict[str, list[tuple[str, str | None, int]]]:
    """Module -> [(imported module, imported name or None, line)], module and function level."""
    return {name: [(target, what, node.lineno) for node in _scan(path).imports
                   for target, what in _imported(name, path, node, modules)
                   if target in modules and target != name]
            for name, path in modules.items()}


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the set of package modules it imports."""
    return {name: {target for target, _, _ in found}
            for name, found in imports(modules).items()}


def cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of ``graph`` with more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(frozenset(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def private_uses(modules: dict[str, Path]) -> list[tuple[str, int, str]]:
    """(module, line, name) of every private name a package module uses from another."""
    found = imports(modules)
    defined = {name: _scan(path).defined for name, path in modules.items()}
    out = [(name, line, what) for name in modules for _, what, line in found[name]
           if what is not None and _private(what)]
    for name, path in modules.items():
        origin = {what: target for target, what, _ in found[name] if what is not None}
        elsewhere = set().union(*(d for other, d in defined.items() if other != name))
        for line, attr, own, bases in _scan(path).attributes:
            if attr in defined[name] or attr not in elsewhere:
                continue
            if not (own and any(attr in defined[origin[b]] for b in bases if b in origin)):
                out.append((name, line, attr))
    return sorted(set(out))


def test_no_import_cycle():
    found = [sorted(c) for c in cycles(import_graph(module_files())) if c not in ALLOWED_CYCLES]
    assert not found, f"import cycles in cncinterp/: {found}"


def test_allowed_cycles_are_still_there():
    present = set(cycles(import_graph(module_files())))
    gone = [sorted(c) for c in ALLOWED_CYCLES if c not in present]
    assert not gone, f"no longer a cycle, remove it from ALLOWED_CYCLES: {gone}"


def test_no_private_name_used_across_modules():
    found = [f"{m}:{line}: {what}" for m, line, what in private_uses(module_files())
             if (m, what) not in ALLOWED_PRIVATE]
    assert not found, "private names used across modules:\n" + "\n".join(found)


def _package(root: Path, files: dict[str, str]) -> dict[str, Path]:
    for relative, text in files.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return module_files(root)


def test_the_checks_find_a_late_import_cycle_and_a_private_call(tmp_path):
    modules = _package(tmp_path / "pkg", {
        "__init__.py": "",
        "low.py": "from .sub.high import run\n\n\ndef _helper():\n    pass\n",
        "sub/__init__.py": "",
        "sub/high.py": "def run(interp):\n    import pkg.low as low\n    low._helper()\n"
                       "    interp._scale()\n",
        "host.py": "class Host:\n    def _scale(self):\n        return 1.0\n",
        "base.py": "class Base:\n    def _hook(self):\n        pass\n",
        "child.py": "from .base import Base\n\n\nclass Child(Base):\n"
                    "    def go(self):\n        self._hook()\n",
    })
    assert cycles(import_graph(modules)) == [frozenset({"pkg.low", "pkg.sub.high"})]
    assert private_uses(modules) == [("pkg.sub.high", 3, "_helper"), ("pkg.sub.high", 4, "_scale")]


def test_pyproject_lists_every_package():
    """``[tool.setuptools] packages`` names every package of cncinterp/, so that a fresh,
    non-editable install (CI's) holds them all."""
    import tomllib

    listed = set(tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"][
        "setuptools"]["packages"])
    found = {".".join(("cncinterp", *p.parent.relative_to(PACKAGE).parts))
             for p in PACKAGE.rglob("__init__.py")}
    assert listed == found


#: The packages of cncinterp in layers (docs/pipeline.md, "Layers"), and what each may
#: import. ``base`` is jit, numba_cache and portable_math; ``api``, ``warm`` and the
#: package ``cncinterp`` itself are the top-level modules. The stream is the seam: the
#: program side produces it, the path and timing sides consume it and never import the
#: program side.
_BELOW_PIPELINE = {"base", "stream", "machine", "output", "program", "path", "timing", "servo"}
ALLOWED_IMPORTS = {
    "base": set(),
    "stream": {"base"},
    "machine": {"base", "stream"},
    "output": {"base", "machine"},
    "program": {"base", "stream", "machine"},
    "path": {"base", "stream"},
    "timing": {"base", "stream", "path"},
    "servo": {"base", "machine", "output"},
    "pipeline": _BELOW_PIPELINE,
    "analysis": _BELOW_PIPELINE | {"pipeline"},
    "api": _BELOW_PIPELINE | {"pipeline"},
    "cli": _BELOW_PIPELINE | {"pipeline", "analysis", "api"},
    "warm": {"cli"},
    "cncinterp": set(),
}


def _layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "cncinterp"
    return "base" if parts[1] in ("jit", "numba_cache", "portable_math") else parts[1]


def test_imports_run_down_the_layers():
    """Every import between two packages goes down ``ALLOWED_IMPORTS``: nothing in path/ or
    timing/ imports program/, nothing below pipeline/ imports it, and so on."""
    wrong = sorted(f"{a} -> {b}" for a, bs in import_graph(module_files()).items() for b in bs
                   if _layer(a) != _layer(b) and _layer(b) not in ALLOWED_IMPORTS[_layer(a)])
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_every_package_has_a_layer():
    assert {_layer(m) for m in module_files()} == set(ALLOWED_IMPORTS)
