"""The layout, checked against the source: the import graph (built with ``ast``, function-level and
TYPE_CHECKING imports included) has no cycle, imports only downward in the layer order, and no module
imports another module's private name; docs/architecture.md shows the same layers; modules and
functions stay short."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "flexarm_pin"

LAYERS = (  # bottom to top; a module imports only from its own layer and the ones before it
    "core",
    "model",
    "simulation",
    "control",
    "design",
    "config",
    "preshape",
    "validation",
    "report",
    "studies",
    "identify",
    "cli",
)

TOP_LEVEL = {  # modules at the package's top, for users' short imports, and the layer they sit in
    "flexarm_pin.errors": "core",  # the typed errors every layer raises
}

# Known exceptions to the rules (none today): an entry names a cycle, an upward import or a private
# import that a change could not avoid yet. Each entry must still be found: a stale entry fails the check.
KNOWN_CYCLES: set[frozenset[str]] = set()
KNOWN_UPWARD: set[tuple[str, str]] = set()
KNOWN_PRIVATE: set[tuple[str, str]] = set()

MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80
DEPRECATED = "the old path goes in the next release"  # the text of the former paths' re-exports


# --------------------------------------------------------------------------------------
# The import graph
# --------------------------------------------------------------------------------------


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def source_files(package: Path = PACKAGE) -> dict[str, Path]:
    """Every module of the package by name, the former paths' re-exports left out (nothing imports them)."""
    out = {}
    for path in sorted(package.rglob("*.py")):
        if DEPRECATED in path.read_text():
            continue
        out[module_name(path, package.parent)] = path
    return out


def imports(path: Path, modules: set[str], root: Path = ROOT) -> list[tuple[str, str | None, int]]:
    """(imported module, name imported from it or None, line) for each import in ``path``, at any depth.

    ``from a.b import c`` is an import of module ``a.b.c`` when that is a module, else of name ``c``
    of ``a.b``; relative imports are resolved from the file's package.
    """
    name = module_name(path, root)
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package[: len(package) - node.level + 1])
                source = f"{base}.{node.module}" if node.module else base
            else:
                source = node.module or ""
            for a in node.names:
                full = f"{source}.{a.name}"
                out.append((full, None, node.lineno) if full in modules else (source, a.name, node.lineno))
    return [(m, n, line) for m, n, line in out if m == "flexarm_pin" or m.startswith("flexarm_pin.")]


def module_aliases(path: Path, modules: set[str], root: Path = ROOT) -> dict[str, str]:
    """Local names bound to flexarm_pin modules (``from a import b as k``, ``import a.b as k``)."""
    out = {}
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update({a.asname: a.name for a in node.names if a.asname and a.name in modules})
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.update(
                {a.asname or a.name: f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in modules}
            )
    return out


def graph(package: Path = PACKAGE) -> tuple[dict[str, set[str]], list[tuple[str, str, int]]]:
    """(module -> the modules it imports, [(module, private name used, line)])."""
    files = source_files(package)
    modules = set(files)
    root = package.parent
    edges: dict[str, set[str]] = {m: set() for m in modules}
    private = []
    for m, path in files.items():
        for target, name, line in imports(path, modules, root):
            if target != m:
                edges[m].add(target)
            if name and name.startswith("_") and not name.startswith("__") and target != m:
                private.append((m, f"{target}.{name}", line))
        aliases = module_aliases(path, modules, root)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases:
                if node.attr.startswith("_") and not node.attr.startswith("__"):
                    private.append((m, f"{aliases[node.value.id]}.{node.attr}", node.lineno))
    return edges, private


def layer(module: str) -> int:
    """Index of a module's layer; the package root sits above every layer."""
    if module in TOP_LEVEL:
        return LAYERS.index(TOP_LEVEL[module])
    parts = module.split(".")
    return len(LAYERS) if len(parts) == 1 else LAYERS.index(parts[1])


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def upward(edges: dict[str, set[str]]) -> set[tuple[str, str]]:
    return {(m, t) for m, targets in edges.items() for t in targets if layer(t) > layer(m)}


def test_every_module_is_in_a_layer():
    outside = sorted(m for m in source_files() if m != "flexarm_pin" and m not in TOP_LEVEL and m.split(".")[1] not in LAYERS)
    assert not outside, f"modules outside every layer: {outside}"


def test_the_import_graph_has_no_cycle():
    edges, _ = graph()
    found = {frozenset(c) for c in cycles(edges)}
    assert not found - KNOWN_CYCLES, f"import cycles: {[sorted(c) for c in found - KNOWN_CYCLES]}"
    assert not KNOWN_CYCLES - found, f"cycles listed as known but gone: {[sorted(c) for c in KNOWN_CYCLES - found]}"


def test_imports_go_down_the_layers():
    edges, _ = graph()
    found = upward(edges)
    new = sorted(found - KNOWN_UPWARD)
    assert not new, "imports up the layers (module -> imported): " + ", ".join(f"{m} -> {t}" for m, t in new)
    assert not KNOWN_UPWARD - found, f"upward imports listed as known but gone: {sorted(KNOWN_UPWARD - found)}"


def test_no_module_imports_another_modules_private_name():
    _, private = graph()
    found = {(m, name) for m, name, _ in private}
    new = sorted((m, name, line) for m, name, line in private if (m, name) not in KNOWN_PRIVATE)
    assert not new, "private names imported: " + ", ".join(f"{m}:{line} uses {name}" for m, name, line in new)
    assert not KNOWN_PRIVATE - found, f"private imports listed as known but gone: {sorted(KNOWN_PRIVATE - found)}"


# The checks above on a small package made for them: each fails on what it must catch.


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    package = tmp_path / "flexarm_pin"
    for rel, text in {"__init__.py": "", **files}.items():
        path = package / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return package


def test_the_graph_sees_function_level_type_checking_and_relative_imports(tmp_path):
    package = _package(
        tmp_path,
        {
            "core/__init__.py": "",
            "core/a.py": "def f():\n    from flexarm_pin.model import b\n",
            "model/__init__.py": "",
            "model/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..core.a import f\n",
            "model/c.py": "from . import b\nfrom .b import _hidden\nfrom flexarm_pin.model import b as k\nk._other\n",
        },
    )
    edges, private = graph(package)
    assert edges["flexarm_pin.core.a"] == {"flexarm_pin.model.b"}
    assert edges["flexarm_pin.model.b"] == {"flexarm_pin.core.a"}
    assert cycles(edges) == [["flexarm_pin.core.a", "flexarm_pin.model.b"]]
    assert upward(edges) == {("flexarm_pin.core.a", "flexarm_pin.model.b")}
    assert {name for _, name, _ in private} == {"flexarm_pin.model.b._hidden", "flexarm_pin.model.b._other"}


def test_importing_the_package_root_counts_as_upward(tmp_path):
    package = _package(tmp_path, {"core/__init__.py": "", "core/a.py": "from flexarm_pin import __version__\n"})
    edges, private = graph(package)
    assert upward(edges) == {("flexarm_pin.core.a", "flexarm_pin")} and not private


# --------------------------------------------------------------------------------------
# docs/architecture.md shows the same layers
# --------------------------------------------------------------------------------------

ARCHITECTURE = ROOT / "docs" / "architecture.md"


def doc_layers(text: str) -> list[str]:
    """The subpackages of the doc's layer table (the rows of the table under '## Layers'), in order."""
    section = text.split("## Layers", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^\|\s*\d+\s*\|\s*`(\w+)/`", section, flags=re.M)


def test_the_doc_lists_the_layers_in_the_declared_order():
    assert doc_layers(ARCHITECTURE.read_text()) == list(reversed(LAYERS))  # the table reads top to bottom


def test_the_doc_names_every_module_of_each_subpackage():
    text = ARCHITECTURE.read_text()
    missing = []
    for m, path in source_files().items():
        parts = m.split(".")
        if len(parts) < 3 or parts[-1] == "__main__":
            continue  # the package root, a layer's own __init__, python -m
        name = f"`{parts[-1]}/`" if path.name == "__init__.py" else f"`{parts[-1]}`"
        if name not in text:
            missing.append(m)
    assert not missing, f"docs/architecture.md does not name {missing}"


# --------------------------------------------------------------------------------------
# Sizes
# --------------------------------------------------------------------------------------


def _is_numba_kernel(node: ast.FunctionDef) -> bool:
    return any("jit" in ast.unparse(d) for d in node.decorator_list)


def sizes(package: Path = PACKAGE) -> tuple[list[tuple[int, str]], list[tuple[int, str]]]:
    """([(lines, module)], [(lines, module:function)]), longest first; numba kernels left out."""
    mods, funcs = [], []
    for m, path in source_files(package).items():
        text = path.read_text()
        mods.append((len(text.splitlines()), m))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and not _is_numba_kernel(node):
                assert node.end_lineno is not None
                funcs.append((node.end_lineno - node.lineno + 1, f"{m}:{node.lineno} {node.name}"))
    return sorted(mods, reverse=True), sorted(funcs, reverse=True)


def test_sizes_are_measured(tmp_path):
    long = "def f():\n" + "    x = 1\n" * 90
    kernel = "@numba.njit(cache=True)\ndef k():\n" + "    x = 1\n" * 90
    package = _package(tmp_path, {"core/__init__.py": "", "core/a.py": long + kernel})
    mods, funcs = sizes(package)
    assert ("flexarm_pin.core.a", 183) in {(m, n) for n, m in mods}
    assert [name for n, name in funcs if n > MAX_FUNCTION_LINES] == ["flexarm_pin.core.a:1 f"]


def test_no_module_or_function_is_too_long():
    mods, funcs = sizes()
    print("longest modules:", *(f"{n:5d} {m}" for n, m in mods[:10]), sep="\n  ")
    print("longest functions:", *(f"{n:5d} {f}" for n, f in funcs[:15]), sep="\n  ")
    too_long = [f"{m} ({n} lines)" for n, m in mods if n > MAX_MODULE_LINES]
    too_long += [f"{f} ({n} lines)" for n, f in funcs if n > MAX_FUNCTION_LINES]
    assert not too_long, f"over {MAX_MODULE_LINES} lines a module or {MAX_FUNCTION_LINES} a function: {too_long}"
