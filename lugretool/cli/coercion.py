"""The command line's values converted without pydantic where the conversion is plain.

Since typer 0.29 every parameter's value goes through a pydantic ``TypeAdapter`` built when the
command runs: importing pydantic and building the adapters of one command's 20-30 options
takes about 0.3 s, a fifth of a small job. The options of lugretool are plain: text, paths,
numbers, flags and lists of text or paths. :func:`plain_coercion` gives each such parameter a
conversion that handles the unambiguous values itself: a ``str`` kept as it is, a path made a
:class:`~pathlib.Path` and then checked by typer's own path checks, a flag's ``bool`` kept,
a decimal number read by ``float`` / ``int``. Everything else (a malformed number, ``nan``, an empty path, a type this
module does not know) goes to the conversion typer would have used, built only then, so its
result and its error message are typer's. ``tests/cli/test_coercion.py`` checks every option of
every command against typer's conversion, value by value.

With a typer that converts otherwise (before 0.29, or a later change of its internals), the
parameters are left as typer made them.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args, get_origin

try:
    from typer._coercion import RuntimeParam, TypeDescriptor, build_runtime_param
    from typer._param_types import coerce_cli_path
except ImportError:  # a typer without runtime parameters: nothing to replace
    RuntimeParam = None  # type: ignore[assignment,misc]

#: decimal numbers as ``float`` and pydantic read them alike (no sign ``+``, no ``_``, no ``.5``)
_FLOAT = re.compile(r"-?[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?")
#: integers as ``int`` and pydantic read them alike (short enough for both)
_INT = re.compile(r"-?[0-9]{1,18}")
#: no answer from the plain conversion: typer's converts the value
_UNSURE = object()


def _plain_path(value: Any, descriptor: Any, param: Any, ctx: Any) -> Any:
    """A non-empty path string as a :class:`~pathlib.Path` (what pydantic makes of it), then
    typer's own checks (exists, file or directory, readable) with their messages."""
    if isinstance(value, str) and value and "\0" not in value:
        value = Path(value)
    if not isinstance(value, Path):
        return _UNSURE
    try:
        return coerce_cli_path(value, descriptor.parameter_info, path_type=Path, param=param, ctx=ctx)
    except TypeError:  # a typer whose path check is called otherwise: its own conversion
        return _UNSURE


def _plain_scalar(kind: Any, value: Any, descriptor: Any, param: Any, ctx: Any) -> Any:
    if kind is str:
        return value if isinstance(value, str) else _UNSURE
    if kind is bool:
        return value if isinstance(value, bool) else _UNSURE
    if kind is float:
        if isinstance(value, float):
            return value
        if isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str) and _FLOAT.fullmatch(value):
            number = float(value)
            return number if math.isfinite(number) else _UNSURE
        return _UNSURE
    if kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, str) and _INT.fullmatch(value):
            return int(value)
        return _UNSURE
    if kind is Path:
        return _plain_path(value, descriptor, param, ctx)
    return _UNSURE


def _is_plain(info: Any) -> bool:
    """No range, parser or click type of its own: typer converts by the annotation alone."""
    return all(getattr(info, name, None) is None for name in ("min", "max", "parser", "click_type"))


if RuntimeParam is not None:

    @dataclass(frozen=True)
    class PlainRuntimeParam(RuntimeParam):
        """A parameter's conversion: the plain one where it is sure, else typer's."""

        descriptor: TypeDescriptor

        @functools.cached_property
        def _typer(self) -> Any:
            return build_runtime_param(self.descriptor)

        def _coerce_value(self, value: Any, param: Any, ctx: Any) -> Any:
            annotation: Any = self.annotation
            if get_origin(annotation) is list:
                (kind,) = get_args(annotation)
                items = value if isinstance(value, list | tuple) else [value]
                plain = [_plain_scalar(kind, item, self.descriptor, param, ctx) for item in items]
                if not any(item is _UNSURE for item in plain):
                    return plain
            else:
                plain = _plain_scalar(annotation, value, self.descriptor, param, ctx)
                if plain is not _UNSURE:
                    return plain
            return self._typer._coerce_value(value, param=param, ctx=ctx)


def plain_coercion(command: Any) -> Any:
    """Give ``command``'s parameters (in place) the plain conversion where typer would build a
    pydantic adapter for a text, path, flag, number or list annotation, also to those it adds
    when it parses (the help option). Returns ``command``."""
    if RuntimeParam is None or command is None or getattr(command, "_plain_coercion", False):
        return command
    install(command.params)
    own = command.get_params

    def get_params(ctx: Any) -> list[Any]:
        return install(own(ctx))

    command.get_params = get_params
    command._plain_coercion = True
    return command


def install(params: list[Any]) -> list[Any]:
    """Give each of ``params`` without a conversion yet the plain one, where it applies.
    Returns ``params``."""
    if RuntimeParam is None:
        return params
    for param in params:
        descriptor = getattr(param, "type_descriptor", None)
        if getattr(param, "_runtime_param", False) is not None or descriptor is None:
            continue
        annotation = descriptor.annotation
        kind = get_args(annotation)[0] if get_origin(annotation) is list else annotation
        if (
            kind in (str, bool, float, int, Path)
            and descriptor.file_annotation is None
            and _is_plain(descriptor.parameter_info)
        ):
            try:
                param._runtime_param = PlainRuntimeParam(
                    parameter_info=descriptor.parameter_info, annotation=annotation, descriptor=descriptor
                )
            except TypeError:  # a typer whose runtime parameters take other fields: left as it is
                return params
    return params
