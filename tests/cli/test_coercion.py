"""The plain conversion of the command line's values (:mod:`lugretool.cli.coercion`) against
typer's own, pydantic-based one: for every option and argument of every command, value by value
(the forms a user types, malformed ones, and the defaults' Python values), both give the same
value of the same type, or both refuse it with the same message."""

from __future__ import annotations

from pathlib import Path

import pytest
import typer
from typer._click import Context
from typer._click.exceptions import BadParameter
from typer._coercion import build_runtime_param

from lugretool.cli.app import app
from lugretool.cli.coercion import PlainRuntimeParam

TEXT = ["abc", "", " x ", "1e3", "-", "ü", "a,b"]
FLOATS = ["1", "1.5", "-2.25", "1e3", "1E-3", "2.5e+2", "+1", ".5", "1.", "nan", "inf", "-inf", "1e400"]
FLOATS += ["1_000", " 1", "1 ", "abc", "", "0x10", "--1", 3, 2.5, -0.0, True]
INTS = ["1", "-3", "007", "0", "1.0", "1.5", "+2", "1e3", "abc", "", " 4", "99999999999999999999", 5, 5.0, False]


def _commands() -> list[tuple[str, object, Context]]:
    """Every command of the app as its group hands it over, with a context to parse it in."""
    root = typer.main.get_command(app)
    found = [("lugretool", root, Context(root))]
    index = 0
    while index < len(found):
        _, group, ctx = found[index]
        index += 1
        for name in getattr(group, "commands", {}):
            command = group.get_command(ctx, name)
            found.append(
                (f"{ctx.info_name or 'lugretool'} {name}", command, Context(command, parent=ctx, info_name=name))
            )
    return found


def _params() -> list[tuple[str, object, Context]]:
    params = []
    for label, command, ctx in _commands():
        for param in command.get_params(ctx):
            params.append((f"{label} {param.name}", param, ctx))
    return params


def _samples(kind: object, tmp: Path) -> list[object]:
    existing = tmp / "exists.txt"
    existing.write_text("x")
    paths = ["a/b.mcap", "", ".", str(existing), str(tmp), "-", Path("x.toml"), "nul\0l"]
    return {str: TEXT, float: FLOATS, int: INTS, bool: [True, False, "yes"], Path: paths}[kind]


def _outcome(runtime: object, value: object, param: object, ctx: Context) -> tuple[str, object]:
    try:
        result = runtime._coerce_value(value, param=param, ctx=ctx)
    except BadParameter as error:
        return "refused", error.format_message()
    kinds = [type(item) for item in result] if isinstance(result, list) else None
    return "value", (repr(result), type(result), kinds)  # repr: nan equals nan


def test_every_parameter_converts_as_typer_does(tmp_path):
    params = _params()
    plain = [(label, param, ctx) for label, param, ctx in params if isinstance(param._runtime_param, PlainRuntimeParam)]
    # every option of lugretool is plain: text, paths, numbers, flags and lists of these
    assert len(plain) == len([p for p in params if hasattr(p[1], "type_descriptor")]) > 150
    compared = refused = 0
    for label, param, ctx in plain:
        runtime = param._runtime_param
        reference = build_runtime_param(param.type_descriptor)
        annotation = param.type_descriptor.annotation
        is_list = getattr(annotation, "__origin__", None) is list
        kind = annotation.__args__[0] if is_list else annotation
        for sample in _samples(kind, tmp_path):
            value = (sample, sample) if is_list else sample
            ours, theirs = _outcome(runtime, value, param, ctx), _outcome(reference, value, param, ctx)
            assert ours == theirs, f"{label}: {value!r}"
            compared += 1
            refused += ours[0] == "refused"
    # the samples reach both sides: accepted values and refusals with typer's message
    assert compared > 1000 and 100 < refused < compared


@pytest.mark.parametrize("text", ["1", "-2.25", "1e3", "2.5E-3"])
def test_a_decimal_number_is_read_without_typer_s_adapter(text):
    """The plain path answers for plain numbers (the fallback is built only when needed)."""
    (param,) = [p for label, p, _ in _params() if label == "lugretool simulate duration"]
    runtime = param._runtime_param
    assert runtime._coerce_value(text, param=param, ctx=None) == float(text)
    assert "_typer" not in vars(runtime)
