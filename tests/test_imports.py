"""No circle of files: the imports of replay/, perception/, planner/ and eval/ form a DAG.

Every `import` and `from ... import` in a file counts, wherever it stands (module level, inside
a function, under `if TYPE_CHECKING:`): a circle that a function-local import keeps from failing
at import time is still a circle. Relative imports are resolved against the file's package.
`from pkg import name` is an edge to the module `pkg.name` when that is a file, else to `pkg`
itself (its `__init__.py`). Importing `a.b.c` also runs `a/__init__.py` and `a/b/__init__.py`;
those implicit edges are not counted (a package's `__init__` re-exporting its own modules would
otherwise always close a circle), but an explicit `from a import name` inside package `a` is.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("replay", "perception", "planner", "eval")


def module_files(root: Path, packages: Iterable[str]) -> dict[str, Path]:
    """Dotted module name -> source file, for every .py file below the packages."""
    out: dict[str, Path] = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _resolve_from(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The absolute module a `from X import ...` reads from."""
    if not node.level:
        return node.module or ""
    parts = (module if is_package else module.rpartition(".")[0]).split(".")
    if node.level - 1 >= len(parts):
        raise ValueError(f"{module}: relative import goes above the top-level package")
    base = parts[: len(parts) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def file_imports(source: str, module: str, *, is_package: bool, known: Iterable[str]) -> dict[str, int]:
    """Project modules (from `known`) that `source` imports -> line of the first import."""
    known = set(known)
    edges: dict[str, int] = {}

    def add(target: str, line: int) -> None:
        if target in known and target != module:
            edges.setdefault(target, line)

    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_from(node, module, is_package)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                add(sub if sub in known else base, node.lineno)
    return dict(sorted(edges.items(), key=lambda kv: kv[1]))


def import_graph(root: Path, packages: Iterable[str] = PACKAGES) -> dict[str, dict[str, int]]:
    """module -> {imported project module: line}, over every file of the packages."""
    files = module_files(root, packages)
    return {
        module: file_imports(
            path.read_text(encoding="utf-8"), module,
            is_package=path.name == "__init__.py", known=files,
        )
        for module, path in files.items()
    }


def _successors(graph: Mapping[str, Iterable[str]]) -> dict[str, list[str]]:
    succ = {v: sorted(set(ws)) for v, ws in graph.items()}
    for ws in list(succ.values()):
        for w in ws:
            succ.setdefault(w, [])
    return succ


def find_cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """One circle `[a, b, ..., a]` per knot (strongly connected component of more than one
    module), each a shortest circle through the knot's smallest name; sorted."""
    succ = _successors(graph)
    return sorted(_circle_in(comp, succ) for comp in knots(graph))


def knots(graph: Mapping[str, Iterable[str]]) -> list[set[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    succ = _successors(graph)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[set[str]] = []
    for root in sorted(succ):
        if root in index:
            continue
        work: list[tuple[str, int]] = [(root, 0)]
        while work:
            v, i = work.pop()
            if i == 0:
                index[v] = low[v] = len(index)
                stack.append(v)
                on_stack.add(v)
            if i < len(succ[v]):
                work.append((v, i + 1))
                w = succ[v][i]
                if w not in index:
                    work.append((w, 0))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            if low[v] == index[v]:
                comp: set[str] = set()
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.add(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    components.append(comp)
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
    return components


def _circle_in(comp: set[str], succ: Mapping[str, list[str]]) -> list[str]:
    """A shortest circle through the smallest module of a strongly connected component."""
    start = min(comp)
    prev: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt: list[str] = []
        for v in frontier:
            for w in succ[v]:
                if w not in comp:
                    continue
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(prev[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if w not in prev:
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"not strongly connected: {sorted(comp)}")  # pragma: no cover


def describe(cycle: list[str], graph: Mapping[str, Mapping[str, int]]) -> str:
    """`a (line 3) -> b (line 7) -> a`: each arrow with the line of a's import of b."""
    steps = [f"{a} (line {graph[a][b]}) -> " for a, b in zip(cycle[:-1], cycle[1:], strict=True)]
    return "".join(steps) + cycle[-1]


# --- the project ----------------------------------------------------------------------------
# Knots allowed for now: none. (An entry names a knot another change is about to cut, so the
# gate holds for every other file meanwhile; `test_known_knots_still_exist` fails once it is
# gone, so the entry cannot go stale.)
KNOWN_KNOTS: tuple[frozenset[str], ...] = ()


def _report(graph: Mapping[str, Mapping[str, int]], found: list[set[str]]) -> str:
    succ = _successors(graph)
    lines = []
    for comp in sorted(found, key=min):
        lines.append(describe(_circle_in(comp, succ), graph))
        if len(comp) > 2:
            lines.append(f"    (the knot holds {len(comp)} files: {', '.join(sorted(comp))})")
    return "\n".join(lines)


def test_no_import_circles() -> None:
    graph = import_graph(REPO)
    assert len(graph) > 50 and any(graph.values()), "the walk found no modules or no imports"
    found = [k for k in knots(graph) if frozenset(k) not in KNOWN_KNOTS]
    assert not found, "import circles between files:\n" + _report(graph, found)


def test_known_knots_still_exist() -> None:
    have = {frozenset(k) for k in knots(import_graph(REPO))}
    gone = [sorted(k) for k in KNOWN_KNOTS if k not in have]
    assert not gone, f"no longer a knot, remove from KNOWN_KNOTS: {gone}"


# --- the finder itself ----------------------------------------------------------------------
def test_find_cycles_on_small_graphs() -> None:
    assert find_cycles({}) == []
    assert find_cycles({"a": ["b"], "b": ["c"], "c": []}) == []
    assert find_cycles({"a": ["b", "c"], "b": ["d"], "c": ["d"], "d": []}) == []  # a diamond
    assert find_cycles({"a": ["b"], "b": ["a"]}) == [["a", "b", "a"]]
    assert find_cycles({"z": ["y"], "y": ["x"], "x": ["z"], "w": ["z"]}) == [["x", "z", "y", "x"]]
    two = find_cycles({"a": ["b"], "b": ["a"], "c": ["d"], "d": ["e"], "e": ["c"], "f": ["a"]})
    assert two == [["a", "b", "a"], ["c", "d", "e", "c"]]
    # a long chain back to the start, with a shortcut: the shortest circle is reported
    assert find_cycles({"a": ["b"], "b": ["c"], "c": ["d", "a"], "d": ["a"]}) == [
        ["a", "b", "c", "a"]
    ]


def test_knots_agree_with_mutual_reachability() -> None:
    """On random graphs: two modules share a knot exactly when each reaches the other."""
    import random

    rng = random.Random(15)
    for _ in range(200):
        n = rng.randint(1, 9)
        names = [f"m{i}" for i in range(n)]
        graph = {v: [w for w in names if w != v and rng.random() < 0.2] for v in names}

        def reach(v: str, graph: dict[str, list[str]] = graph) -> set[str]:
            seen, todo = set(), [v]
            while todo:
                for w in graph[todo.pop()]:
                    if w not in seen:
                        seen.add(w)
                        todo.append(w)
            return seen

        r = {v: reach(v) for v in names}
        expect = {
            frozenset({v} | {w for w in names if w in r[v] and v in r[w]}) for v in names
        }
        expect = {k for k in expect if len(k) > 1}
        assert {frozenset(k) for k in knots(graph)} == expect, graph
        for cycle in find_cycles(graph):
            assert cycle[0] == cycle[-1] and all(
                b in graph[a] for a, b in zip(cycle[:-1], cycle[1:], strict=True)
            )


def _write(root: Path, files: Mapping[str, str]) -> None:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)


def test_walk_sees_function_local_relative_and_type_checking_imports(tmp_path: Path) -> None:
    _write(tmp_path, {
        "pkg/__init__.py": "from pkg.api import open_it\n",
        "pkg/api.py": "def open_it():\n    from .backends import disk\n    return disk\n",
        "pkg/backends/__init__.py": "",
        "pkg/backends/disk.py": (
            "from typing import TYPE_CHECKING\n"
            "if TYPE_CHECKING:\n    from ..api import open_it\n"
        ),
        "other/__init__.py": "",
        "other/user.py": "import pkg.backends.disk\nfrom pkg import open_it\nimport os\n",
    })
    graph = import_graph(tmp_path, ["pkg", "other"])
    assert graph["pkg.api"] == {"pkg.backends.disk": 2}
    assert graph["pkg.backends.disk"] == {"pkg.api": 3}
    assert graph["other.user"] == {"pkg.backends.disk": 1, "pkg": 2}
    assert graph["pkg.backends"] == {}
    cycles = find_cycles(graph)
    assert cycles == [["pkg.api", "pkg.backends.disk", "pkg.api"]]
    assert describe(cycles[0], graph) == (
        "pkg.api (line 2) -> pkg.backends.disk (line 3) -> pkg.api"
    )


def test_package_init_edges(tmp_path: Path) -> None:
    """`from pkg import submodule` is an edge to the submodule; `from pkg import name` to
    pkg/__init__.py, which closes a circle when __init__ imports the importer."""
    _write(tmp_path, {
        "pkg/__init__.py": "from pkg.a import A\n",
        "pkg/a.py": "from pkg import b\nA = 1\n",
        "pkg/b.py": "from pkg import A\n",
    })
    graph = import_graph(tmp_path, ["pkg"])
    assert graph["pkg.a"] == {"pkg.b": 1}
    assert graph["pkg.b"] == {"pkg": 1}
    assert find_cycles(graph) == [["pkg", "pkg.a", "pkg.b", "pkg"]]


def test_relative_import_above_top_level_is_refused() -> None:
    with pytest.raises(ValueError, match="above the top-level package"):
        file_imports("from ... import x\n", "pkg.mod", is_package=False, known=[])
