"""Guardrail: every physical quantity in a public numpydoc docstring carries its unit.

A quantity is an entry of a ``Parameters``, ``Returns`` or ``Attributes`` section whose type is
a float or an array of floats (``float``, ``array``, ``ndarray``, ``tuple of float`` ...). Its
line or description must hold a unit in brackets, e.g. ``velocity : float  Piston velocity.
[m/s]``; ``[1]`` or ``[-]`` marks a dimensionless one (STYLE: units in brackets).
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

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
