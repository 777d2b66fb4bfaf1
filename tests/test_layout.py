"""Package layout rules: planner/ is standalone; every package is typed."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
OURS = {"replay", "perception", "planner", "eval"}
ALLOWED = {
    "planner": set(),
    "replay": set(),
    "perception": {"replay"},
    "eval": {"replay", "perception", "planner"},
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("pkg", sorted(OURS))
def test_dependency_direction(pkg: str) -> None:
    bad = []
    for f in sorted((REPO / pkg).rglob("*.py")):
        for name in _imports(f) & OURS - {pkg} - ALLOWED[pkg]:
            bad.append(f"{f.relative_to(REPO)} imports {name}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("pkg", sorted(OURS))
def test_py_typed(pkg: str) -> None:
    assert (REPO / pkg / "py.typed").is_file()
