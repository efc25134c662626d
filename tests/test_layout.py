"""The package's layout as a rule: imports point only downward, and every import names something that exists.

Layers, bottom to top (README, "The package, layer by layer"):

* core: the top-level modules and ``synthetic/`` -- what a student reads top to bottom;
* ``training/`` and ``analysis/``: each on the core alone (neither imports the other);
* ``lessons/``: may use the core, training and analysis;
* ``commands/``: may use anything.

Read with ``ast``, never imported: relative and absolute imports, function-level ones included.
"""

from __future__ import annotations

import ast
import functools
import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "agn_lite"

CORE, TRAINING, ANALYSIS, LESSONS, COMMANDS = "core", "training", "analysis", "lessons", "commands"
#: What each layer may import from the package, itself included.
MAY_IMPORT = {
    CORE: {CORE},
    TRAINING: {CORE, TRAINING},
    ANALYSIS: {CORE, ANALYSIS},
    LESSONS: {CORE, TRAINING, ANALYSIS, LESSONS},
    COMMANDS: {CORE, TRAINING, ANALYSIS, LESSONS, COMMANDS},
}
#: The one upward import allowed: ``agn_lite.doctor()`` for students whose sliders do not show.
#: ``doctor`` uses the standard library only, so ``import agn_lite`` stays light.
EXCEPTIONS = {("agn_lite", "agn_lite.commands.doctor")}


def layer(module: str) -> str:
    """The layer of a dotted module name of the package."""
    parts = module.split(".")
    if parts[1:2] == ["__main__"]:
        return COMMANDS  # ``python -m agn_lite``: the command line's entry point
    if len(parts) > 2 and parts[1] in (TRAINING, ANALYSIS, LESSONS, COMMANDS):
        return parts[1]
    return CORE


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@functools.cache
def module_path(module: str) -> Path | None:
    """The file of a dotted module name, None when there is none."""
    base = REPO / Path(*module.split("."))
    for path in (base / "__init__.py", base.with_suffix(".py")):
        if path.is_file():
            return path
    return None


def _bound(statements) -> set[str]:
    names = set()
    for node in statements:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                names |= {n.id for n in ast.walk(target) if isinstance(n, ast.Name)}
        elif isinstance(node, (ast.If, ast.Try, ast.With)):
            names |= _bound(node.body + getattr(node, "orelse", []) + getattr(node, "finalbody", []))
            for handler in getattr(node, "handlers", []):
                names |= _bound(handler.body)
    return names


@functools.cache
def top_level_names(module: str) -> set[str]:
    """What ``from module import name`` can find: top-level bindings, and submodules of a package."""
    path = module_path(module)
    names = _bound(ast.parse(path.read_text()).body)
    if path.name == "__init__.py":
        names |= {p.stem for p in path.parent.glob("*.py")} | {p.parent.name for p in path.parent.glob("*/__init__.py")}
    return names


def imports(tree: ast.AST, module: str, package: bool):
    """``(line, imported module, name or None)`` for every import of the package in ``tree``.

    ``from a.b import c`` yields ``a.b.c`` when ``c`` is a module, else ``a.b`` with the name ``c``.
    """
    here = module if package else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "agn_lite":
                    yield node.lineno, alias.name, None
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = here.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] != "agn_lite":
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                yield (node.lineno, sub, None) if module_path(sub) else (node.lineno, base, alias.name)


MODULES = sorted(PACKAGE.rglob("*.py"))


def _where(path: Path, line: int) -> str:
    return f"{path.relative_to(REPO)}:{line}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_only_downward(path):
    module = module_name(path)
    wrong = []
    for line, target, _ in imports(ast.parse(path.read_text()), module, path.name == "__init__.py"):
        if module_path(target) is None or (module, target) in EXCEPTIONS:
            continue  # a missing module is the next test's to report
        if layer(target) not in MAY_IMPORT[layer(module)]:
            wrong.append(f"{_where(path, line)}: {module} ({layer(module)}) imports {target} ({layer(target)})")
    assert not wrong, "imports point only downward (core < training, analysis < lessons < commands):\n" + "\n".join(
        wrong
    )


def _stale(path: Path, tree: ast.AST, module: str, package: bool) -> list[str]:
    stale = []
    for line, target, name in imports(tree, module, package):
        if module_path(target) is None:
            stale.append(f"{_where(path, line)}: no module {target}")
        elif name is not None and name != "*" and name not in top_level_names(target):
            stale.append(f"{_where(path, line)}: {target} has no {name}")
    return stale


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_import_of_the_package_exists(path):
    stale = _stale(path, ast.parse(path.read_text()), module_name(path), path.name == "__init__.py")
    assert not stale, "\n".join(stale)


def _code(path: Path) -> str:
    """A Python file, or a notebook's code cells (lines of IPython magics left out)."""
    if path.suffix != ".ipynb":
        return path.read_text()
    cells = [c for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code"]
    lines = "".join("".join(c["source"]) + "\n" for c in cells).splitlines()
    return "\n".join(line for line in lines if not line.lstrip().startswith(("%", "!")))


USERS = sorted(
    [*(REPO / "tests").rglob("*.py"), *(REPO / "notebooks").glob("*.ipynb"), *(REPO / "notebooks").rglob("*.py")]
    + [*PACKAGE.rglob("*.ipynb")]
)


@pytest.mark.parametrize("path", USERS, ids=lambda p: str(p.relative_to(REPO)))
def test_tests_notebooks_and_solutions_import_what_exists(path):
    """The users of the package too: an import, or a dotted string such as a monkeypatch target, naming a module
    that moved fails here instead of at run time."""
    tree = ast.parse(_code(path))
    stale = _stale(path, tree, "tests", True)
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.startswith("agn_lite."):
            parts = node.value.split(".")
            if not all(p.isidentifier() for p in parts):
                continue
            known = max(k for k in range(1, len(parts) + 1) if module_path(".".join(parts[:k])))
            found = ".".join(parts[:known])
            if known < len(parts) and parts[known] not in top_level_names(found):
                last = known == len(parts) - 1
                missing = f"{found} has no {parts[known]}" if last else f"no module {found}.{parts[known]}"
                stale.append(f"{_where(path, node.lineno)}: {missing} ({node.value!r})")
    assert not stale, "\n".join(stale)


def test_the_layers_are_the_readme_s():
    """Every folder of code is a layer the rule knows; the data folders hold no code."""
    folders = {p.parent.relative_to(PACKAGE).parts[0] for p in MODULES if p.parent != PACKAGE}
    assert folders == {"synthetic", TRAINING, ANALYSIS, LESSONS, COMMANDS}
    assert not list((PACKAGE / "weights").glob("*.py")) and not list((PACKAGE / "pages").glob("*.py"))
