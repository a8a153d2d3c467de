"""The module layout of docs/architecture.md, checked: imports go one way (no module imports a layer above its
own, lazily or not) and foldlab's modules form no import cycle."""

from __future__ import annotations

import ast
from pathlib import Path

import foldlab

ROOT = Path(foldlab.__file__).parent

#: docs/architecture.md's layers, lowest first: a module may import its own layer and those below it.
LAYERS = [
    ("errors", "atomic", "outputs", "registry", "plugins", "share"),
    ("data", "backbones", "miners", "aligners", "fusion", "coordinates"),
    ("models", "checkpoint", "loggers", "callbacks"),
    ("embed", "progress"),
    ("session", "alarm", "bundle"),
    ("export", "api", "evaluate", "tools"),
    ("sweep", "train"),
    ("commands", "cli", "__main__"),
]


def _modules() -> dict[str, Path]:
    out = {}
    for p in ROOT.rglob("*.py"):
        parts = p.relative_to(ROOT.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = p
    return out


def _type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _imports(name: str, path: Path, modules: dict[str, Path]) -> tuple[set[str], set[str]]:
    """(module-level, in functions) foldlab modules that ``name`` imports; TYPE_CHECKING blocks skipped."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    skipped = {id(n) for block in ast.walk(tree) if _type_checking(block) for n in ast.walk(block)}
    top_level = {id(n) for n in tree.body}
    top, lazy = set(), set()
    for node in ast.walk(tree):
        if id(node) in skipped or not isinstance(node, (ast.Import, ast.ImportFrom)):
            continue
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            # `from pkg import sub` imports the submodule sub, not all of pkg.
            found = {f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in modules}
            targets = found or ({base} if base in modules else set())
        else:
            targets = {a.name for a in node.names if a.name in modules}
        (top if id(node) in top_level else lazy).update(t for t in targets if t != name)
    return top, lazy


def _layer(module: str) -> int:
    part = module.split(".")[1] if "." in module else ""
    for i, names in enumerate(LAYERS):
        if part in names:
            return i
    raise AssertionError(f"{module}: not in any layer of LAYERS (docs/architecture.md); add it")


def test_no_module_imports_a_layer_above_its_own() -> None:
    modules = _modules()
    upward = []
    for name, path in modules.items():
        if name == "foldlab":
            continue  # the package's lazy API table points at the API layer by design
        top, lazy = _imports(name, path, modules)
        for target in top | lazy:
            if target != "foldlab" and _layer(target) > _layer(name):
                upward.append(f"{name} (layer {_layer(name)}) imports {target} (layer {_layer(target)})")
    assert not upward, "\n".join(sorted(upward))


def test_no_import_cycle_at_module_level() -> None:
    modules = _modules()
    graph = {name: _imports(name, path, modules)[0] for name, path in modules.items()}
    # A submodule's import of its own package's __init__ is how packages work, not a cycle.
    for name in graph:
        graph[name] = {t for t in graph[name] if not name.startswith(t + ".")}
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt) :] + [nxt])
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)
