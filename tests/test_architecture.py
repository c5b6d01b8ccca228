"""Architecture rules of the code base, checked on the source with ``ast`` (nothing is imported).

* no import cycles between the modules of ``rimproc`` and ``simbench``;
* ground truth is read only by the scoring code (``rimproc/score/``) and the recording reader itself;
* library files and functions stay small enough to read;
* tests share fixtures through ``tests/support`` and conftest, never by importing another test module;
* the library never imports the tests, and ``rimproc`` never imports ``simbench``.
"""

from __future__ import annotations

import ast
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("rimproc", "simbench")
MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 120


def _py_files(*tops: str) -> list[Path]:
    return sorted(p for top in tops for p in (ROOT / top).rglob("*.py") if "__pycache__" not in p.parts)


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@lru_cache(maxsize=None)
def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _imports(path: Path):
    """Every import of ``path`` at any depth: (line, imported module, imported names or None).

    Relative imports are resolved against the file's package; ``import a.b.c`` gives ("a.b.c", None),
    ``from a.b import x, y`` gives ("a.b", ["x", "y"]).
    """
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path).rpartition(".")[0]
    for node in ast.walk(_tree(path)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, None
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            yield node.lineno, module, [a.name for a in node.names]


def _import_graph() -> tuple[dict[str, set[str]], dict[tuple[str, str], str]]:
    """Module import graph of rimproc and simbench: edges and where each edge is made ("file:line")."""
    files = {_module_name(p): p for p in _py_files(*PACKAGES)}
    graph: dict[str, set[str]] = {m: set() for m in files}
    where: dict[tuple[str, str], str] = {}
    for mod, path in files.items():
        for line, target, names in _imports(path):
            if names is None:
                targets = [target] if target in files else []
            else:
                targets = []
                for name in names:
                    sub = f"{target}.{name}"
                    if sub in files:
                        targets.append(sub)
                    elif target in files:
                        targets.append(target)
            for t in targets:
                if t != mod:
                    graph[mod].add(t)
                    where.setdefault((mod, t), f"{_rel(path)}:{line}")
    return graph, where


def _strongly_connected_components(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm, iterative; returns the components with more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        m = stack.pop()
                        on_stack.discard(m)
                        comp.append(m)
                        if m == node:
                            break
                    if len(comp) > 1:
                        components.append(sorted(comp))
    return components


def test_no_import_cycles():
    """No cycle in the import graph of the rimproc and simbench modules.

    The graph is built from the source with ``ast``: every ``import`` and ``from ... import`` at any
    depth (function-level lazy imports included), relative imports resolved, restricted to modules
    of the two packages. Edge rules, so that re-exporting package ``__init__`` files make no false
    cycles:

    * ``import a.b.c`` is an edge to ``a.b.c`` only (not to ``a`` or ``a.b``);
    * ``from a.b import name`` is an edge to the module ``a.b.name`` when that module exists, else to
      ``a.b`` (its ``__init__``): a submodule depends on its package's ``__init__`` only when it
      imports a name the ``__init__`` defines;
    * a package ``__init__`` importing its own submodules is an ordinary edge (re-exporting is fine,
      it only closes a cycle if such a submodule imports a name from the ``__init__``).
    """
    graph, where = _import_graph()
    problems = []
    for comp in _strongly_connected_components(graph):
        members = set(comp)
        edges = sorted(f"    {a} -> {b}  ({where[a, b]})" for a in comp for b in graph[a] if b in members)
        problems.append(f"cycle among {', '.join(comp)}:\n" + "\n".join(edges))
    assert not problems, "import cycles:\n" + "\n".join(problems)


def _is_docstring(node: ast.AST, parents: dict[ast.AST, ast.AST]) -> bool:
    parent = parents.get(node)
    return isinstance(parent, ast.Expr) and isinstance(parents.get(parent), (ast.Module, ast.ClassDef,
                                                                              ast.FunctionDef, ast.AsyncFunctionDef))


def test_truth_read_only_in_scoring():
    """Outside rimproc/score/ (and rimproc/io.py, which defines the accessors), no code reads truth.

    Flags string constants used as HDF5 paths into the truth group (``"truth"`` or ``"truth/..."``,
    f-strings included, docstrings excepted) and the accessors ``.truth`` / ``.has_truth``.
    """
    offenders = []
    for path in _py_files("rimproc"):
        rel = _rel(path)
        if rel.startswith("rimproc/score/") or rel == "rimproc/io.py":
            continue
        tree = _tree(path)
        parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                if (node.value == "truth" or node.value.startswith("truth/")) and not _is_docstring(node, parents):
                    offenders.append((rel, node.lineno, f"string {node.value!r}"))
            elif isinstance(node, ast.Attribute) and node.attr in ("truth", "has_truth"):
                offenders.append((rel, node.lineno, f"attribute .{node.attr}"))
    listing = [f"{rel}:{line}: {what}" for rel, line, what in sorted(offenders)]
    assert not listing, "ground truth read outside rimproc/score/:\n" + "\n".join(listing)


def test_library_file_sizes():
    """No library module is longer than MAX_FILE_LINES lines."""
    too_long = []
    for path in _py_files(*PACKAGES):
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > MAX_FILE_LINES:
            too_long.append(f"{_rel(path)}: {n} lines")
    assert not too_long, f"files over {MAX_FILE_LINES} lines:\n" + "\n".join(too_long)


def test_function_sizes():
    """No library function or method is longer than MAX_FUNCTION_LINES lines (decorators excluded)."""
    too_long = []
    for path in _py_files(*PACKAGES):
        for node in ast.walk(_tree(path)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    too_long.append(f"{_rel(path)}:{node.lineno}: {node.name} {n} lines")
    too_long.sort()
    assert not too_long, f"functions over {MAX_FUNCTION_LINES} lines:\n" + "\n".join(too_long)


def _imported_modules(path: Path):
    """(line, dotted name) of everything ``path`` imports: modules, and module.name for from-imports."""
    for line, module, names in _imports(path):
        yield line, module
        for name in names or ():
            if name != "*":
                yield line, f"{module}.{name}" if module else name


def test_no_test_imports_another_test():
    """Test modules share code through tests/support and conftest fixtures, not by importing each other."""
    offenders = []
    for path in _py_files("tests"):
        for line, name in _imported_modules(path):
            parts = name.split(".")
            if parts[0] == "tests" and any(p.startswith("test_") for p in parts[1:]):
                offenders.append(f"{_rel(path)}:{line}: imports {name}")
    offenders.sort()
    assert not offenders, "test modules importing test modules:\n" + "\n".join(offenders)


def _imports_of_package(tops: tuple[str, ...], package: str) -> list[str]:
    found = []
    for path in _py_files(*tops):
        for line, module, _ in _imports(path):
            if module == package or module.startswith(package + "."):
                found.append(f"{_rel(path)}:{line}: imports {module}")
    return found


def test_library_does_not_import_tests():
    offenders = _imports_of_package(PACKAGES, "tests")
    assert not offenders, "the library imports the tests:\n" + "\n".join(offenders)


def test_rimproc_never_imports_simbench():
    offenders = _imports_of_package(("rimproc",), "simbench")
    assert not offenders, "rimproc imports simbench:\n" + "\n".join(offenders)
