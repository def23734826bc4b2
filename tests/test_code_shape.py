"""The functions of ``sb3_peril/peril/`` stay short enough to read at once: at most :data:`MAX_LINES` lines each.

A function's length is its ``def`` line through the last line of its body, docstring, comments and blank lines
included (methods and nested functions count on their own). A parameter list of more than :data:`MAX_SIGNATURE_LINES`
lines is left out of the count: the constructors whose keyword arguments are PERIL's and SB3's public API, one a line
as ruff writes them, are measured by their ``def`` line and their body.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "sb3_peril" / "peril"
#: the most lines of a function
MAX_LINES = 60
#: a longer parameter list (the lines after the ``def`` line and before the body) is not counted in the length
MAX_SIGNATURE_LINES = 30

Function = ast.FunctionDef | ast.AsyncFunctionDef

SHORT_FUNCTIONS = '''
def short(a, b):
    """Doc."""

    return a + b


class C:
    def method(self):
        def inner():
            pass
'''


def functions(tree: ast.AST, prefix: str = "") -> list[tuple[str, Function]]:
    """Every function of ``tree`` with its qualified name (``Class.method``, ``function.nested``).

    :param tree: a parsed module, or a class or function within it.
    :param prefix: the qualified name of ``tree`` and a dot (``""`` for a module).
    """
    found = []
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            found.append((prefix + node.name, node))
            found += functions(node, f"{prefix}{node.name}.")
        elif isinstance(node, ast.ClassDef):
            found += functions(node, f"{prefix}{node.name}.")
    return found


def length(function: Function) -> int:
    """The lines of ``function`` as this module counts them: ``def`` line to the end of its body, without a parameter
    list of more than :data:`MAX_SIGNATURE_LINES` lines.

    :param function: a parsed function (its decorators are not counted).
    """
    assert function.end_lineno is not None
    parameter_lines = function.body[0].lineno - function.lineno - 1
    lines = function.end_lineno - function.lineno + 1
    return lines - parameter_lines if parameter_lines > MAX_SIGNATURE_LINES else lines


def lengths() -> dict[str, int]:
    """The length of every function of the package's modules, by ``module.py:qualified name``."""
    found = {}
    for path in sorted(PACKAGE.glob("*.py")):
        for name, function in functions(ast.parse(path.read_text(encoding="utf-8"))):
            found[f"{path.name}:{name}"] = length(function)
    return found


def with_parameter_lines(n: int) -> Function:
    """A parsed function whose parameter list takes ``n`` lines (``n - 1`` parameters, then the line that closes it)
    and its body two.

    :param n: lines of the parameter list.
    """
    parameters = "".join(f"    p{i},\n" for i in range(n - 1))
    (_, function), *_ = functions(ast.parse(f"def f(\n{parameters}) -> None:\n    x = 1\n    return None\n"))
    return function


def test_the_count_follows_the_source() -> None:
    found = {name: length(node) for name, node in functions(ast.parse(SHORT_FUNCTIONS))}
    assert found == {"short": 4, "C.method": 3, "C.method.inner": 2}
    assert length(with_parameter_lines(MAX_SIGNATURE_LINES)) == 1 + MAX_SIGNATURE_LINES + 2  # counted whole
    assert length(with_parameter_lines(MAX_SIGNATURE_LINES + 1)) == 1 + 2  # the def line and the body


def test_the_package_has_functions_to_measure() -> None:
    found = lengths()
    assert len(found) > 200 and "peril.py:PERIL.learn" in found and "evaluation.py:evaluate_tasks" in found


def test_no_function_is_over_the_limit() -> None:
    over = {name: n for name, n in lengths().items() if n > MAX_LINES}
    assert not over, f"functions over {MAX_LINES} lines (split them into well-named helpers): " + ", ".join(
        f"{name} ({n})" for name, n in sorted(over.items())
    )
