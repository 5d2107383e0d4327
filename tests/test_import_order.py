"""The stages import one way: atglab <- transform <- learn <- collect <- use <- analyze <- lab.

A module may import its own package and any package below it, never one above: the simulator and
the online loop never depend on the evaluation, and perception never on the learner. Imports inside
functions count too, so a lazy import cannot hide a cycle; and no two modules import each other
through any chain (an import circle). `lab` holds the development studies
(nothing imports it); `bench` and the tests may import anything. No test module imports another
test module: shared helpers are fixtures in tests/conftest.py.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ORDER = ("atglab", "transform", "learn", "collect", "use", "analyze", "lab")
ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name.split(".")[0]) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module.split(".")[0]))
    return found


def _violations(package: str) -> list[str]:
    rank = ORDER.index(package)
    bad = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for line, top in _imports(path):
            if top in ORDER and ORDER.index(top) > rank:
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {top}")
    return bad


@pytest.mark.parametrize("package", ORDER)
def test_no_import_against_the_order(package: str) -> None:
    assert _violations(package) == []


def test_the_checker_sees_a_violation(tmp_path: Path) -> None:
    module = tmp_path / "probe.py"
    module.write_text("def f():\n    from analyze.sql import refresh_views\n")
    assert (2, "analyze") in _imports(module)


TESTS = ROOT / "tests"


def _test_module_imports(path: Path) -> list[str]:
    """Imports in `path` of another module of tests/ (or of a `tests` package)."""
    local = {p.stem for p in TESTS.glob("*.py")}
    return [
        f"{path.name}:{line} imports {top}"
        for line, top in _imports(path)
        if top == "tests" or (top in local and top != path.stem)
    ]


def test_no_test_module_imports_another() -> None:
    """Shared helpers live in tests/conftest.py (as fixtures) or in a package, never in a test
    module another one imports."""
    assert [bad for path in sorted(TESTS.glob("*.py")) for bad in _test_module_imports(path)] == []


def test_the_checker_sees_a_test_module_import(tmp_path: Path) -> None:
    probe = TESTS / "test_import_order.py"
    assert _test_module_imports(probe) == []
    module = tmp_path / "test_probe.py"
    module.write_text("from conftest import DieOnce\nimport tests.test_world\n")
    found = [top for _, top in _imports(module)]
    assert found == ["conftest", "tests"]
    local = {p.stem for p in TESTS.glob("*.py")}
    assert "conftest" in local


def _module_graph() -> dict[str, set[str]]:
    """Every module of the stages and the modules of the stages it imports (anywhere in it)."""
    modules = {
        ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"): path
        for package in ORDER
        for path in (ROOT / package).rglob("*.py")
    }
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                # `from pkg import mod` imports the module pkg.mod when there is one.
                subs = {f"{node.module}.{alias.name}" for alias in node.names}
                targets |= (subs & modules.keys()) or {node.module}
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each module that reaches itself (depth-first search)."""
    found = []
    for start in sorted(graph):
        stack = [(start, [start])]
        seen = set()
        while stack:
            node, path = stack.pop()
            for nxt in sorted(graph[node]):
                if nxt == start:
                    found.append(path)
                    stack.clear()
                    break
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, [*path, nxt]))
    return found


def test_no_import_circles() -> None:
    """No module imports, through any chain, a module that imports it back: each module can be
    read (and loaded) after the ones it uses."""
    assert _cycles(_module_graph()) == []


def test_the_cycle_finder_sees_a_circle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [
        ["a", "b", "c"],
        ["b", "c", "a"],
        ["c", "a", "b"],
    ]
