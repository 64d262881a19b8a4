"""The dependency rule, read from the source: the core imports neither envs nor baselines,
envs never import baselines, and an import inside a function says why it is deferred."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"timegen": ROOT / "timegen", "timegen.envs": ROOT / "envs",
            "timegen.baselines": ROOT / "baselines"}  # fmt: skip
FORBIDDEN = {
    "timegen": ("timegen.envs", "timegen.baselines"),
    "timegen.envs": ("timegen.baselines",),
    "timegen.baselines": (),
}
"""Package -> the packages it may not import (so the graph has no cycle)."""


def modules(package: str) -> list[Path]:
    """The source files of ``package`` (its folder; envs/ and baselines/ are not under
    timegen/, see ``[tool.setuptools.package-dir]``)."""
    return sorted(PACKAGES[package].rglob("*.py"))


def imported_names(tree: ast.AST) -> list[tuple[int, str]]:
    """``(line, module)`` of every import in ``tree`` (``from x import y`` gives ``x`` and
    ``x.y``, so ``from timegen import envs`` counts as importing ``timegen.envs``)."""
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.append((node.lineno, node.module))
            names += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
    return names


@pytest.mark.parametrize("package", list(PACKAGES))
def test_a_package_never_imports_the_packages_above_it(package):
    offences = [
        f"{path.relative_to(ROOT)}:{line}: imports {name}"
        for path in modules(package)
        for line, name in imported_names(ast.parse(path.read_text()))
        if any(name == bad or name.startswith(bad + ".") for bad in FORBIDDEN[package])
    ]
    assert offences == []


def test_the_core_does_not_name_envs_or_baselines_even_in_text():
    """The issue's check: grep for the two package names finds nothing in the core."""
    pattern = re.compile(r"timegen.envs|timegen.baselines|from timegen import (envs|baselines)")
    hits = [
        f"{path.relative_to(ROOT)}:{n}"
        for path in modules("timegen")
        for n, text in enumerate(path.read_text().splitlines(), 1)
        if pattern.search(text)
    ]
    assert hits == []


def deferred_imports(tree: ast.AST) -> list[ast.stmt]:
    """Import statements inside a function body."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            found += [n for n in ast.walk(node) if isinstance(n, ast.Import | ast.ImportFrom)]
    return found


@pytest.mark.parametrize("package", list(PACKAGES))
def test_an_import_inside_a_function_is_commented(package):
    """Imports go at the top of a module; one deferred on purpose (a heavy optional
    dependency, CLI start-up) carries a comment on its line saying why."""
    uncommented = []
    for path in modules(package):
        lines = path.read_text().splitlines()
        for node in deferred_imports(ast.parse("\n".join(lines))):
            if "#" not in lines[node.lineno - 1]:
                uncommented.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert uncommented == []
