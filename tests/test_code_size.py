"""Small modules with one job: no module of the stages over 600 lines, no function over 80, and
imports at the top of a module.

Lines are counted as `ast` does (a function from its `def` to its last line, decorators not
included). An import inside a function is allowed only where it is lazy on purpose: a module of
LAZY (an optional extra, or one that slows the start of every command), or a function of
IN_FUNCTION with the reason it imports late. bench/ and the tests may do as they like.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("atglab", "transform", "learn", "collect", "use", "analyze", "lab")
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80

# Top-level module -> why it is imported where it is used.
LAZY = {
    "ray": "an optional extra (the cluster executor): everything else works without it",
    "matplotlib": "0.3 s more on the start of every command, for the few that draw",
}
# (module path, function) -> why that function imports late.
IN_FUNCTION = {
    ("collect/__main__.py", "_main"): "the simulator loads once the flags are good (0.8 s)",
    ("collect/recorder.py", "_serve"): "Rerun loads after the writer ignores SIGINT and SIGTERM",
}


def _modules() -> list[Path]:
    return sorted(path for package in PACKAGES for path in (ROOT / package).rglob("*.py"))


def _functions(tree: ast.AST) -> list[ast.FunctionDef | ast.AsyncFunctionDef]:
    return [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]


def _size_violations(name: str, source: str) -> list[str]:
    bad = []
    lines = len(source.splitlines())
    if lines > MAX_MODULE_LINES:
        bad.append(f"{name}: {lines} lines (at most {MAX_MODULE_LINES})")
    for node in _functions(ast.parse(source, filename=name)):
        assert node.end_lineno is not None
        length = node.end_lineno - node.lineno + 1
        if length > MAX_FUNCTION_LINES:
            bad.append(
                f"{name}:{node.lineno} {node.name}: {length} lines (at most {MAX_FUNCTION_LINES})"
            )
    return bad


def _imported(node: ast.Import | ast.ImportFrom) -> list[str]:
    if isinstance(node, ast.ImportFrom):
        return ["." * node.level + (node.module or "")]
    return [alias.name for alias in node.names]


def _import_violations(name: str, source: str) -> list[str]:
    """Imports inside functions of module `name` that neither LAZY nor IN_FUNCTION allows."""
    bad = []
    for function in _functions(ast.parse(source, filename=name)):
        if (name, function.name) in IN_FUNCTION:
            continue
        for node in ast.walk(function):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                bad += [
                    f"{name}:{node.lineno} {function.name} imports {module}"
                    for module in _imported(node)
                    if module.split(".")[0] not in LAZY
                ]
    return bad


def _checked(check) -> list[str]:
    return [
        bad
        for path in _modules()
        for bad in check(path.relative_to(ROOT).as_posix(), path.read_text())
    ]


def test_no_module_or_function_too_long() -> None:
    assert _checked(_size_violations) == []


def test_imports_at_the_top() -> None:
    assert _checked(_import_violations) == []


def test_every_allowed_function_still_imports_late() -> None:
    """An entry of IN_FUNCTION whose function no longer imports anything goes."""
    late = set()
    for path in _modules():
        name = path.relative_to(ROOT).as_posix()
        for function in _functions(ast.parse(path.read_text(), filename=name)):
            if any(isinstance(n, (ast.Import, ast.ImportFrom)) for n in ast.walk(function)):
                late.add((name, function.name))
    assert set(IN_FUNCTION) - late == set()


def _probe_function(lines: int) -> str:
    return "def f():\n" + "    x = 1\n" * (lines - 1)


@pytest.mark.parametrize(
    ("source", "found"),
    [
        (_probe_function(80), []),
        (_probe_function(81), ["probe.py:1 f: 81 lines (at most 80)"]),
        ("x = 1\n" * 600, []),
        ("x = 1\n" * 601, ["probe.py: 601 lines (at most 600)"]),
    ],
)
def test_the_size_check_sees_a_long_module_or_function(source: str, found: list[str]) -> None:
    assert _size_violations("probe.py", source) == found


def test_the_import_check_sees_an_import_in_a_function() -> None:
    source = (
        "import os\n"
        "def f():\n"
        "    import json\n"
        "    from atglab import parts\n"
        "    import matplotlib.pyplot as plt\n"
        "    import ray\n"
        "class C:\n"
        "    def m(self):\n"
        "        from . import sibling\n"
    )
    assert _import_violations("probe.py", source) == [
        "probe.py:3 f imports json",
        "probe.py:4 f imports atglab",
        "probe.py:9 m imports .",
    ]
    assert _import_violations("collect/recorder.py", "def _serve():\n    import json\n") == []
