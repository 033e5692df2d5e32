"""The package's structure holds: no import cycles, and no layer imports a layer above it.

Layers, from the bottom: the core types and errors; the computation packages (the localiser,
the tracker, the metrics, the geometry, the offline baseline), which never read or write files;
the adapters that do (``io``, the simulator ``sim``, the pages and pictures of ``viz``); the
whole jobs (``jobs``); the command line (``cli``); and the public API on top (``crowdtrack``
itself). Imports are read from the source (every ``import``, also inside functions, except under
``if TYPE_CHECKING:``), so a lazy import cannot hide a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "crowdtrack"

#: Layer of each top-level module or subpackage of crowdtrack; a module may import its own layer or lower.
LAYERS = {
    "errors": 0, "types": 0, "config": 0, "datasets": 0, "_arrays": 0, "_lazy": 0,
    "metrics": 1, "track": 1, "localise": 1, "geo": 1, "offline": 1,
    "io": 2, "sim": 2, "viz": 2,
    "jobs": 3,
    "cli": 4,
    "": 5,  # crowdtrack/__init__.py: the public API
}
#: The computation packages: pure functions of arrays, no files, no command line.
COMPUTE = ("track", "metrics", "localise", "geo", "offline")
#: Calls that read or write files, which the computation packages must not make.
FILE_CALLS = {"open", "read_text", "write_text", "read_bytes", "write_bytes", "mkdir", "imread", "imwrite", "load",
              "save", "savez", "savez_compressed", "loadtxt", "savetxt", "rmtree", "unlink", "iterdir", "glob",
              "rglob"}
#: Objects whose ``load``/``save`` are not file access (``torch.load`` is; ``json.loads`` is not in the list).
FILE_OBJECTS = {"torch", "np", "numpy", "cv2", "shutil", "Path", "path", "json", "yaml", "pickle"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skipped: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return skipped


def _imports(path: Path) -> set[str]:
    """The crowdtrack modules ``path`` imports (a ``from a import b`` of a submodule counts as ``a.b``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skipped = _type_checking_nodes(tree)
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "crowdtrack")
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.split(".")[0] == "crowdtrack":
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
    return found


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    return {name: {m for m in _imports(path) if m in modules and m != name} for name, path in modules.items()}


GRAPH = _graph()


def _layer(module: str) -> tuple[str, int]:
    top = module.split(".")[1] if module.count(".") else ""
    return top, LAYERS[top]


def test_every_part_of_the_package_has_a_layer() -> None:
    assert {_layer(m)[0] for m in GRAPH} <= set(LAYERS)


def test_no_import_cycles() -> None:
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(module: str) -> None:
        state[module] = 1
        path.append(module)
        for dep in sorted(GRAPH[module]):
            if state.get(dep) == 1:
                cycle = path[path.index(dep):] + [dep]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if dep not in state:
                visit(dep)
        path.pop()
        state[module] = 2

    for module in sorted(GRAPH):
        if module not in state:
            visit(module)


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_no_module_imports_a_layer_above_it(module: str) -> None:
    top, rank = _layer(module)
    above = sorted(d for d in GRAPH[module] if _layer(d)[1] > rank)
    assert not above, f"{module} (layer {top or 'api'}) imports {above}"


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if _layer(m)[0] in COMPUTE))
def test_computation_never_touches_files_or_the_command_line(module: str) -> None:
    assert not any(_layer(d)[0] in ("io", "cli", "jobs") for d in GRAPH[module])
    path = PACKAGE.parent / (module.replace(".", "/") + ".py")
    if not path.is_file():
        path = PACKAGE.parent / module.replace(".", "/") / "__init__.py"
    tree = ast.parse(path.read_text(encoding="utf-8"))
    calls = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        if isinstance(func, ast.Name) and func.id == "open":
            calls.append("open()")
        elif isinstance(func, ast.Attribute) and func.attr in FILE_CALLS:
            owner = ast.unparse(func.value)
            if func.attr in ("load", "save") and owner.split(".")[0] not in FILE_OBJECTS:
                continue  # e.g. a model's own load_state_dict-like methods
            calls.append(f"{owner}.{func.attr}()")
    assert not calls, f"{module} touches files: {calls}"
    assert not any(isinstance(n, ast.Import | ast.ImportFrom) and "typer" in ast.unparse(n) for n in ast.walk(tree))
