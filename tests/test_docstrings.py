"""Every public function, method and class of the package has a numpydoc docstring: a Parameters
section when it takes arguments, a Returns (or Yields) section when it returns a value."""

import ast
import re
from pathlib import Path

import pytest

import diffswarm

SRC = Path(diffswarm.__file__).resolve().parent
SECTION = r"^\s*{}\s*\n\s*-{{3,}}\s*$"


def _returns_value(fn) -> bool:
    """Does ``fn`` itself (not a nested function) return a value or yield?"""
    stack = list(fn.body)
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if isinstance(node, ast.Return) and node.value is not None and not (isinstance(node.value, ast.Constant) and node.value.value is None):
            return True
        if isinstance(node, (ast.Yield, ast.YieldFrom)):
            return True
        stack.extend(ast.iter_child_nodes(node))
    return False


def _arguments(fn) -> list:
    a = fn.args
    names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs] + ([a.vararg.arg] if a.vararg else []) + ([a.kwarg.arg] if a.kwarg else [])
    return [n for n in names if n not in ("self", "cls")]


def _public(tree):
    """(qualified name, node) of the module's public functions and classes and their public methods."""
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
            yield node.name, node
            if isinstance(node, ast.ClassDef):
                for sub in node.body:
                    if isinstance(sub, ast.FunctionDef) and not sub.name.startswith("_"):
                        yield f"{node.name}.{sub.name}", sub


def _problems(path: Path) -> list:
    out = []
    for name, node in _public(ast.parse(path.read_text(encoding="utf-8"))):
        doc = ast.get_docstring(node)
        where = f"{path.relative_to(SRC)}:{node.lineno} {name}"
        if not doc:
            out.append(f"{where}: no docstring")
            continue
        if not isinstance(node, ast.FunctionDef):
            continue
        if any(isinstance(d, ast.Name) and d.id == "property" for d in node.decorator_list):
            continue  # a property reads as an attribute: its docstring says what it is
        if _arguments(node) and not re.search(SECTION.format("Parameters"), doc, re.M):
            out.append(f"{where}: no Parameters section")
        if _returns_value(node) and not re.search(SECTION.format("(Returns|Yields)"), doc, re.M):
            out.append(f"{where}: no Returns section")
    return out


FILES = sorted(p for p in SRC.rglob("*.py") if p.name != "_version.py")


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_public_docstrings_are_numpydoc(path):
    problems = _problems(path)
    assert not problems, "\n".join(problems)
