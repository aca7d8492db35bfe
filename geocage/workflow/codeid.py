"""Code identity of a stage: what its cache key holds of the project's source.

A stage's code is its module plus every project module it imports, transitively,
found by walking the syntax trees (imports inside functions and relative imports
included; importing ``a.b.c`` runs ``a/__init__.py`` and ``a/b/__init__.py`` too, so
those belong to the closure as well). Each module counts as its syntax tree with
docstrings removed, so a comment, a docstring or a re-wrapped line changes no key,
while any change to what the code does changes exactly the keys of the stages whose
closure holds the module. The syntax tree's form depends on Python's minor version,
which is part of the identity.

Pure functions over a project root (``root``, the folder that holds ``geocage/`` and
``stages/``): nothing is imported, so a copy of the tree can be examined as well.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import sys
from pathlib import Path

PROJECT_PACKAGES = ("geocage", "stages")  # top-level packages whose modules count as project code


def python_minor() -> str:
    """``"3.11"``: the syntax trees hashed by :func:`module_digest` differ between minor versions."""
    return f"{sys.version_info.major}.{sys.version_info.minor}"


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    """Remove the docstring (a leading string expression) of the module, every class and
    every function, in place; an emptied body gets ``pass`` so the tree stays valid."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return tree


@functools.lru_cache(maxsize=4096)
def module_digest(source: str | bytes) -> str:
    """SHA-256 of a module's syntax tree without docstrings, positions or comments:
    equal for two sources that differ only in formatting, comments or docstrings."""
    tree = _strip_docstrings(ast.parse(source))
    dump = ast.dump(tree, annotate_fields=True, include_attributes=False)
    return hashlib.sha256(dump.encode()).hexdigest()


def module_path(name: str, root: Path) -> Path | None:
    """File of the project module ``name`` (``geocage.mesh.io``) under ``root``: the
    module's ``.py`` file or its package's ``__init__.py``; None if it is not there."""
    parts = name.split(".")
    if parts[0] not in PROJECT_PACKAGES:
        return None
    base = root.joinpath(*parts)
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


def module_name(path: Path, root: Path) -> str:
    """``geocage/mesh/io.py`` -> ``geocage.mesh.io``; a package's ``__init__.py`` -> the package."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_package(name: str, root: Path) -> bool:
    path = module_path(name, root)
    return path is not None and path.name == "__init__.py"


def imported_names(path: Path, root: Path) -> set[str]:
    """Project modules that the module at ``path`` names in an import statement anywhere
    (module level, in functions, under ``if``): absolute and relative, with
    ``from package import submodule`` resolved to the submodule."""
    name = module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in _import_nodes(path.read_bytes(), str(path)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.add(target)
            if _is_package(target, root):  # from geocage.scores import winding: a submodule
                found.update(f"{target}.{alias.name}" for alias in node.names
                             if module_path(f"{target}.{alias.name}", root) is not None)
    return {module for module in found if module_path(module, root) is not None}


@functools.lru_cache(maxsize=4096)
def _import_nodes(source: bytes, filename: str) -> tuple[ast.AST, ...]:
    """The import statements of a module's source, wherever they stand."""
    return tuple(node for node in ast.walk(ast.parse(source, filename=filename))
                 if isinstance(node, (ast.Import, ast.ImportFrom)))


def _with_parents(name: str) -> list[str]:
    """``a.b.c`` -> ``["a", "a.b", "a.b.c"]``: importing a module runs its packages' ``__init__``."""
    parts = name.split(".")
    return [".".join(parts[: i + 1]) for i in range(len(parts))]


def import_closure(module: str, root: Path) -> list[str]:
    """Every project module that importing ``module`` can load, itself included, sorted:
    its imports, theirs, and so on, with the packages that hold each of them."""
    seen: set[str] = set()
    todo = _with_parents(module)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        path = module_path(name, root)
        if path is None:
            raise FileNotFoundError(f"{name}: no such project module under {root}")
        for imported in imported_names(path, root):
            todo.extend(parent for parent in _with_parents(imported) if parent not in seen)
    return sorted(seen)


def _third_party_names(path: Path) -> set[str]:
    """Top-level names of the modules outside the project that a module imports anywhere
    (``scipy`` for ``from scipy.spatial import cKDTree``), the standard library left out."""
    names = set()
    for node in _import_nodes(path.read_bytes(), str(path)):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module.split(".")[0])
    return {name for name in names if name not in PROJECT_PACKAGES and name not in sys.stdlib_module_names}


@functools.lru_cache(maxsize=1)
def _providers() -> dict[str, list[str]]:
    """Top-level import name -> the installed distributions that provide it (read once per
    process: scanning the installed distributions takes a good part of a second)."""
    from importlib.metadata import packages_distributions

    return packages_distributions()


def closure_libraries(module: str, root: Path, closure: list[str] | None = None) -> list[str]:
    """The distributions (as pip names them: ``PyYAML``, ``rerun-sdk``) of every library the
    import closure of ``module`` imports (``closure``, if the caller has it already),
    sorted; a name no installed distribution provides stays as it is imported, so that it
    is recorded as absent rather than dropped."""
    providers = _providers()
    names = set()
    for name in import_closure(module, root) if closure is None else closure:
        names |= _third_party_names(module_path(name, root))
    return sorted({dist for name in names for dist in providers.get(name, [name])})


def closure_digests(module: str, root: Path) -> dict[str, str]:
    """``{relative path: module digest}`` of the import closure of ``module``."""
    return {module_path(name, root).relative_to(root).as_posix(): module_digest(module_path(name, root).read_bytes())
            for name in import_closure(module, root)}


def import_graph(root: Path) -> dict[str, set[str]]:
    """Direct imports between every project module under ``root``: module -> the project
    modules it names (packages' implicit ``__init__`` runs not counted)."""
    graph = {}
    for package in PROJECT_PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            graph[module_name(path, root)] = imported_names(path, root) - {module_name(path, root)}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` as a list of modules (first == last), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(node: str, path: list[str]) -> list[str] | None:
        state[node] = 1
        for child in sorted(graph.get(node, ())):
            if state.get(child) == 1:
                return path[path.index(child):] + [child] if child in path else [node, child, node]
            if child not in state:
                found = visit(child, path + [child])
                if found:
                    return found
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state:
            found = visit(start, [start])
            if found:
                return found
    return None
