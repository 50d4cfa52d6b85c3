"""The house rule, checked from the imports themselves: data flows one way through the layers.

``python -m pincal._layers`` prints every import that breaks it and exits 1
(0 and nothing printed when the house is in order); the tests run the same check.

Each module belongs to a layer: the folder it lives in under ``pincal/``, or
its own name for a top-level module. ``LAYERS`` orders them, lowest first.
Every import is read, lazy ones (inside functions) and ``TYPE_CHECKING`` ones
included:

- a module imports only from its own layer or lower ones (the command-line
  layer excepted: it is the top; so is ``pincal/__init__.py``, whose public
  names are re-exports imported on first use);
- no module imports itself back through others (no circle), names imported
  from a package's ``__init__`` counted as imports of the modules defining them.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

__all__ = ["LAYERS", "Violation", "check", "import_graph"]

#: The layers, lowest first. A layer may import from the layers before it.
LAYERS = (
    "_version", "errors", "util", "geometry", "robot", "measurements", "identification", "refinement",
    "exports", "simulation", "planning", "reports", "validation", "compensation", "viewer", "pipeline", "demo",
    "cli", "_layers",
)

_PACKAGE = "pincal"
_ROOT = Path(__file__).resolve().parent


class Violation(str):
    """One broken rule, in words (``"pincal.a.b imports pincal.c.d (layer c above b), line 12"``)."""


def _modules(root: Path) -> dict[str, tuple[Path, bool]]:
    """{dotted module name: (path, is a package's __init__)} of every module under ``root``."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = [_PACKAGE, *path.relative_to(root).with_suffix("").parts]
        package = parts[-1] == "__init__"
        if package:
            parts = parts[:-1]
        out[".".join(parts)] = (path, package)
    return out


def _imports(name: str, path: Path, package: bool) -> list[tuple[str, str | None, int]]:
    """(module imported, name imported from it or None, line) of every pincal import in a module."""
    base = name.split(".") if package else name.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = base[: len(base) - node.level + 1] + ([node.module] if node.module else [])
                target = ".".join(parts)
            else:
                target = node.module or ""
            if target == _PACKAGE or target.startswith(_PACKAGE + "."):
                out += [(target, alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names if a.name.split(".")[0] == _PACKAGE]
    return out


def import_graph(root: Path = _ROOT) -> dict[str, list[tuple[str, int]]]:
    """{module: [(module it imports, line), ...]}, names from a package resolved to their module."""
    modules = _modules(root)
    raw = {m: _imports(m, p, pkg) for m, (p, pkg) in modules.items()}

    def defining(target: str, name: str | None, seen: frozenset = frozenset()) -> str:
        """The module that defines ``name`` when imported from ``target`` (a package re-exports it)."""
        if name is not None and f"{target}.{name}" in modules:
            return f"{target}.{name}"
        if name is None or not modules.get(target, (None, False))[1] or target in seen:
            return target
        for sub, imported, _ in raw[target]:
            if imported == name and sub != target:
                return defining(sub, name, seen | {target})
        return target

    return {m: [(defining(t, n), line) for t, n, line in imports] for m, imports in raw.items()}


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def check(root: Path = _ROOT) -> list[Violation]:
    """Every upward import and every import circle under ``root``, in words (empty: in order)."""
    graph = import_graph(root)
    out = []
    for module, imports in graph.items():
        layer = _layer(module)
        if layer not in LAYERS:
            if module != _PACKAGE:
                out.append(Violation(f"{module}: layer {layer!r} is not in pincal._layers.LAYERS"))
            continue
        if layer == "cli":
            continue
        for target, line in imports:
            other = _layer(target)
            if other in LAYERS and LAYERS.index(other) > LAYERS.index(layer):
                out.append(Violation(f"{module} imports {target} (layer {other} above {layer}), line {line}"))
    out += [Violation("import circle: " + " -> ".join(c + [c[0]])) for c in _circles(graph)]
    return out


def _circles(graph: dict[str, list[tuple[str, int]]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan), each as a sorted list."""
    edges = {m: sorted({t for t, _ in imports if t in graph and t != m}) for m, imports in graph.items()}
    index, low, stack, on_stack, groups = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return groups


if __name__ == "__main__":
    problems = check()
    for problem in problems:
        print(problem)
    sys.exit(1 if problems else 0)
