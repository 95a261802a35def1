"""Guardrail: every physical quantity in a public numpydoc docstring carries its unit.

A quantity is an entry of a ``Parameters``, ``Returns`` or ``Attributes`` section whose type is
a float or an array of floats (``float``, ``array``, ``ndarray``, ``tuple of float`` ...). Its
line or description must hold a unit in brackets, e.g. ``velocity : float  Piston velocity.
[m/s]``; ``[1]`` or ``[-]`` marks a dimensionless one (STYLE: units in brackets).
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
from pathlib import Path

import lugretool

QUANTITY_TYPE = re.compile(r"^(float|arrays?\b|ndarray|np\.ndarray|(tuple|list|sequence) of float)", re.IGNORECASE)
UNIT = re.compile(r"\[[^\]]+\]")
SECTIONS = ("Parameters", "Returns", "Attributes")


def _public_callables():
    """(qualified name, function or class) of everything public that lugretool defines."""
    for info in pkgutil.walk_packages(lugretool.__path__, "lugretool."):
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if name.startswith("_"):
                continue
            function = getattr(obj, "py_func", obj)  # a numba dispatcher documents its function
            if inspect.isfunction(function) and function.__module__ == module.__name__:
                yield f"{info.name}.{name}", function
            elif inspect.isclass(obj) and obj.__module__ == module.__name__:
                yield f"{info.name}.{name}", obj
                for method_name, method in vars(obj).items():
                    if not method_name.startswith("_") and inspect.isfunction(method):
                        yield f"{info.name}.{name}.{method_name}", method


def quantities_without_unit(doc: str) -> list[str]:
    """The entries of ``doc`` that are quantities and name no unit."""
    lines = doc.splitlines()
    section, missing = None, []
    for i, line in enumerate(lines):
        if i + 1 < len(lines) and re.fullmatch(r"-{3,}", lines[i + 1].strip()):
            section = line.strip()
            continue
        if section not in SECTIONS or not re.match(r"^\S.* : ", line):
            continue
        kind = line.split(" : ", 1)[1]
        description = []
        for following in lines[i + 1 :]:
            if following and not following.startswith(" "):
                break
            description.append(following)
        if QUANTITY_TYPE.match(kind.strip()) and not UNIT.search(line + " ".join(description)):
            missing.append(line.strip())
    return missing


def test_the_check_finds_a_missing_unit():
    doc = """Do something.

    Parameters
    ----------
    velocity : float
        Piston velocity.
    pressure : float
        Chamber pressure. [Pa]
    name : str
        Not a quantity.

    Returns
    -------
    force : array
        Friction force.
    """
    assert quantities_without_unit(inspect.cleandoc(doc)) == ["velocity : float", "force : array"]


def test_there_are_documented_quantities_to_check():
    documented = [n for n, obj in _public_callables() if "Parameters\n----------" in (inspect.getdoc(obj) or "")]
    assert len(documented) >= 10


def test_every_documented_quantity_has_a_unit():
    missing = {}
    for name, obj in _public_callables():
        if entries := quantities_without_unit(inspect.getdoc(obj) or ""):
            missing[name] = entries
    assert missing == {}


# ---------------------------------------------------------------------------------------------
# equation numbers: the docstrings cite docs/model.md's

_MODEL = Path(__file__).resolve().parents[1] / "docs" / "model.md"
PACKAGE = Path(lugretool.__file__).resolve().parent
_LABEL = r"\(((?:A\.)?\d+)\)"


def _documented_equations() -> dict[str, set[str]]:
    """Each equation docs/model.md numbers, and the left-hand side of its formula: the lines of
    its formula blocks end with their number(s), ``g(v) = ...   (7)``; a number given only in a
    bold heading (``**Mechanics (1).**``) or a table row (``fp, fill chamber 1 (A.4)``) has no
    formula side."""
    labels: dict[str, set[str]] = {}
    text = _MODEL.read_text()
    for span in re.findall(r"\*\*([^*]+)\*\*", text) + re.findall(r"^\|([^|]+)\|", text, re.M):
        numbers = re.findall(_LABEL, span)
        if re.search(rf"{_LABEL}-{_LABEL}", span) and len(numbers) == 2 and not numbers[0].startswith("A."):
            numbers = [str(k) for k in range(int(numbers[0]), int(numbers[1]) + 1)]
        for number in numbers:
            labels.setdefault(number, set())
    for line in text.splitlines():
        if not line.startswith("    "):
            continue
        found = re.search(rf"\s({_LABEL}(?:\s*(?:,|-)\s*{_LABEL})*)\s*$", line)
        if not found:
            continue
        numbers = re.findall(_LABEL, found.group(1))
        if "-" in found.group(1) and len(numbers) == 2 and numbers[0].startswith("A."):
            first, last = (int(n[2:]) for n in numbers)
            numbers = [f"A.{k}" for k in range(first, last + 1)]
        lhs = line[: found.start()].split("=")[0].strip().replace(" ", "").replace("*", "")
        for number in numbers:
            labels.setdefault(number, set()).add(lhs)
    return labels


def _docstrings():
    """(where, text) of every module, class and function docstring of the package."""
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                text = ast.get_docstring(node)
                if text:
                    yield f"{path.relative_to(PACKAGE.parent)}:{getattr(node, 'lineno', 1)}", text


def test_model_md_numbers_the_equations():
    labels = _documented_equations()
    assert labels["7"] == {"g(v)"} and labels["8"] == {"zd"} and labels["9"] == {"f"}
    assert {str(n) for n in range(1, 26)} <= set(labels) and {"A.1", "A.11"} <= set(labels)


def test_every_cited_equation_is_the_one_docs_model_md_numbers():
    """Each "eq. (N)" / "eqs. (N)-(M)" of a docstring names an equation of docs/model.md, and a
    formula written beside it ("zd = v - |v| z / g(v), eq. (8)") is the one numbered N (unless
    the equation is "solved for" another quantity)."""
    labels = _documented_equations()
    symbols: dict[str, set[str]] = {}
    for number, sides in labels.items():
        for side in sides:
            symbols.setdefault(side, set()).add(number)
    cited = 0
    for where, text in _docstrings():
        flat = " ".join(text.split())
        for match in re.finditer(rf"eqs?\. ({_LABEL}(?:\s*(?:,|-)\s*{_LABEL})*)", flat):
            numbers = re.findall(_LABEL, match.group(1))
            cited += 1
            for number in numbers:
                assert number in labels, f"{where}: eq. ({number}) is not an equation of docs/model.md"
            before = flat[max(0, match.start() - 160) : match.start()]
            # the symbol a formula defines: not one term of a sum ("M ydd + f = A (p1 - p2)")
            formulas = re.findall(r"(?<![-+*/=]\s)\b([A-Za-z][\w()|]*)\s=\s", before)
            if formulas and "solved" not in match.string[match.end() : match.end() + 12]:
                side = formulas[-1].replace(" ", "")
                if side in symbols and len(numbers) == 1:
                    assert numbers[0] in symbols[side], (
                        f"{where}: {side} = ... is eq. ({', '.join(sorted(symbols[side]))}) in docs/model.md, "
                        f"not eq. ({numbers[0]})"
                    )
    assert cited > 30
