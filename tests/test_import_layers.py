"""Imports point one way: command line -> compositor/server -> systems -> codecs -> tables,
model and errors. Read from the source with `ast`, so imports inside functions (deferred to
keep start-up quick) and `importlib.import_module("...")` with a literal name count too."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mp4fba", "bifs")

# Top first. A module belongs to the layer with the longest prefix of its name ("=name": that
# module only); it may import its own layer and those below, never one above. A module in no
# layer fails the test: place it. The package's face (mp4fba/__init__.py) may gather names
# from every layer, so it stands on top and no library module imports it.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("command line and API", ("mp4fba.cli", "mp4fba.__main__", "=mp4fba", "mp4fba.api")),
    (
        "compositor, server and batch runner",
        (
            "mp4fba.compositor",
            "mp4fba.server",
            "mp4fba.plot",
            "mp4fba.rdplot",
            "mp4fba.compare",
            "mp4fba.export",
            "mp4fba.batch",
        ),
    ),
    ("systems", ("mp4fba.systems", "mp4fba.conformance")),
    (
        "codecs and file formats",
        ("mp4fba.fba", "mp4fba.tts", "bifs", "mp4fba.mocap", "mp4fba.formats"),
    ),
    (
        "tables, model and errors",
        (
            "mp4fba.errors",
            "mp4fba.inputs",
            "mp4fba.outputs",
            "mp4fba.bitgrammar",
            "mp4fba.bits",
            "mp4fba.textlines",
            "mp4fba._lines",
            "mp4fba.params",
            "mp4fba.animation",
            "mp4fba.body",
        ),
    ),
]


@cache
def modules() -> dict[str, Path]:
    """Dotted name -> file, for every module of the two packages."""
    found = {}
    for package in PACKAGES:
        # .pyx: a compiled extension (mp4fba/fba/_sac) is a module of its own too
        for path in [*(ROOT / package).rglob("*.py"), *(ROOT / package).rglob("*.pyx")]:
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def _module_of(name: str) -> str | None:
    """The known module `name` is, or is inside (a name imported from a module)."""
    while name and name not in modules():
        name = name.rpartition(".")[0]
    return name or None


def imported_names(module: str, path: Path) -> Iterator[tuple[str, int]]:
    """Every dotted name `module` imports (anywhere in the file), with its line."""
    if path.suffix == ".pyx":
        return  # Cython: it imports only the C library, nothing of the two packages
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                anchor = ".".join(parts[: len(parts) - node.level + 1])
                base = f"{anchor}.{base}" if base else anchor
            for alias in node.names:
                yield f"{base}.{alias.name}", node.lineno
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            yield node.args[0].value, node.lineno


@cache
def graph() -> dict[str, list[tuple[str, int]]]:
    """module -> [(imported module, line)] within the two packages."""
    edges: dict[str, list[tuple[str, int]]] = {}
    for module, path in modules().items():
        targets = []
        for name, line in imported_names(module, path):
            target = _module_of(name)
            if target is not None and target != module:
                targets.append((target, line))
        edges[module] = targets
    return edges


def layer_of(module: str) -> int | None:
    """Index into LAYERS (0 = top); the longest matching prefix decides."""
    best: tuple[int, int] | None = None
    for index, (_title, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if prefix.startswith("="):
                matches = module == prefix[1:]
            else:
                matches = module == prefix or module.startswith(prefix + ".")
            if matches and (best is None or len(prefix) > best[0]):
                best = (len(prefix), index)
    return None if best is None else best[1]


def test_every_module_has_a_layer() -> None:
    assert [m for m in modules() if layer_of(m) is None] == []


def test_the_library_never_imports_the_command_line() -> None:
    upward = [
        f"{modules()[m].relative_to(ROOT)}:{line} imports {target}"
        for m, targets in graph().items()
        if layer_of(m) != 0
        for target, line in targets
        if target.startswith("mp4fba.cli")
    ]
    assert upward == []


def test_imports_point_down_the_layers() -> None:
    upward = []
    for module, targets in graph().items():
        here = layer_of(module)
        for target, line in targets:
            there = layer_of(target)
            if here is not None and there is not None and there < here:
                upward.append(
                    f"{modules()[module].relative_to(ROOT)}:{line} ({LAYERS[here][0]}) "
                    f"imports {target} ({LAYERS[there][0]})"
                )
    assert upward == []


def _cycles() -> list[list[str]]:
    """Strongly connected groups of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target, _line in graph()[node]:
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for node in graph():
        if node not in index:
            visit(node)
    return found


def test_no_two_modules_import_each_other() -> None:
    assert _cycles() == []


def test_the_graph_sees_imports_inside_functions() -> None:
    # cli/demux.py imports the demuxer inside run(): the graph must see that edge
    assert "mp4fba.systems.demux" in {target for target, _ in graph()["mp4fba.cli.demux"]}
