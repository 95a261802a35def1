"""``check --update``: the manifest with its expected values replaced by the current results."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Any

from lugretool.check.manifest import CheckOutcome, Entry, Expectation, ManifestError, load_manifest

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_BASIC_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_LITERAL_STRING = re.compile(r"'[^']*'")


def _key_at(text: str, pos: int) -> tuple[list[str], int] | None:
    """A (dotted) TOML key starting at ``pos``: its parts and the position after it."""
    parts: list[str] = []
    while True:
        while pos < len(text) and text[pos] in " \t":
            pos += 1
        for pattern in (_BARE_KEY, _BASIC_STRING, _LITERAL_STRING):
            m = pattern.match(text, pos)
            if m:
                break
        else:
            return None
        token = m.group(0)
        if token.startswith('"'):
            parts.append(tomllib.loads(f"k = {token}")["k"])
        elif token.startswith("'"):
            parts.append(token[1:-1])
        else:
            parts.append(token)
        pos = m.end()
        while pos < len(text) and text[pos] in " \t":
            pos += 1
        if pos < len(text) and text[pos] == ".":
            pos += 1
            continue
        return parts, pos


def _skip_string(text: str, pos: int) -> int:
    m = (_BASIC_STRING if text[pos] == '"' else _LITERAL_STRING).match(text, pos)
    return m.end() if m else len(text)


def _value_scalars(text: str, pos: int, path: list[str], found: list) -> int:
    """Record (key path, start, end) of every scalar of the TOML value at ``pos``, looking
    inside inline tables; return the position after the value."""
    while pos < len(text) and text[pos] in " \t":
        pos += 1
    if pos >= len(text):
        return pos
    if text[pos] == "{":
        pos += 1
        while pos < len(text):
            while pos < len(text) and text[pos] in " \t,":
                pos += 1
            if pos >= len(text) or text[pos] == "}":
                return pos + 1
            key = _key_at(text, pos)
            if key is None or key[1] >= len(text) or text[key[1]] != "=":
                return len(text)
            pos = _value_scalars(text, key[1] + 1, path + key[0], found)
        return pos
    if text[pos] == "[":  # arrays are never expected values: skip them whole
        depth = 0
        while pos < len(text):
            if text[pos] in "\"'":
                pos = _skip_string(text, pos)
                continue
            depth += {"[": 1, "]": -1}.get(text[pos], 0)
            pos += 1
            if depth == 0:
                return pos
        return pos
    if text[pos] in "\"'":
        return _skip_string(text, pos)
    m = re.compile(r"[^\s,}#]+").match(text, pos)
    end = m.end() if m else pos
    found.append((path, pos, end))
    return end


def _expected_quantity(path: list[str]) -> str | None:
    """The quantity whose expected value sits at ``path`` (entry.expect.Q or entry.expect.Q.value)."""
    if len(path) == 3 and path[:2] == ["entry", "expect"]:
        return path[2]
    if len(path) == 4 and path[:2] == ["entry", "expect"] and path[3] == "value":
        return path[2]
    return None


def _writable_result(value: Any) -> bool:
    """A result that can become an expected value: a boolean or a finite number."""
    return isinstance(value, bool) or (isinstance(value, int | float) and math.isfinite(value))


#: a result within tolerance that moved by less than this (relative) keeps its expected value:
#: the last digits of a float differ between machines and BLAS builds, and rewriting them would
#: churn a lab's manifest on every update
CHURN = 1e-12


def _needs_update(expectation: Expectation, got: Any) -> bool:
    """Is ``got`` out of tolerance, or moved by more than :data:`CHURN` relative?"""
    if not expectation.passes(got):
        return True
    if isinstance(expectation.value, bool) or isinstance(got, bool):
        return bool(got) != bool(expectation.value)
    value = float(expectation.value)
    return abs(float(got) - value) > CHURN * max(abs(value), abs(float(got)))


def _toml_scalar(value: Any) -> str:
    return ("true" if value else "false") if isinstance(value, bool) else repr(float(value))


def updated_manifest_text(manifest: Path, outcome: CheckOutcome) -> tuple[str, list[str]]:
    """The manifest with each expected value replaced by the current result, and a diff.

    Only expected values change, wherever the manifest writes them: ``Q = 1.0`` or
    ``Q = { value = 1.0, ... }`` in an ``[entry.expect]`` table, ``[entry.expect.Q]`` tables,
    inline ``expect = { ... }`` tables and dotted keys such as ``expect.Q.value = 1.0``, with bare,
    "quoted" or 'literal' keys and entry names. Comments, order and tolerances are kept, and so
    are expectations with a ``source`` (a truth or a published value is not a result to follow)
    and values within tolerance that moved by less than :data:`CHURN` relative.

    Raises
    ------
    ManifestError
        If an expected value that differs from its result could not be rewritten (the text
        written is checked by parsing it again).
    """
    entries = load_manifest(manifest, True)
    by_name = {e.name: e for e in entries}
    text = Path(manifest).read_text(encoding="utf-8")
    names = [item.get("name") for item in tomllib.loads(text).get("entry", [])]
    lines = text.splitlines(keepends=True)
    changes: list[str] = []
    table: list[str] = []
    index = -1
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        if stripped.startswith("["):
            array = stripped.startswith("[[")
            key = _key_at(stripped, 2 if array else 1)
            table = key[0] if key else []
            if array and table == ["entry"]:
                index += 1
            continue
        if not 0 <= index < len(names) or names[index] not in outcome.results:
            continue
        name = names[index]
        key = _key_at(line, 0)
        if key is None or key[1] >= len(line) or line[key[1]] != "=":
            continue
        found: list = []
        _value_scalars(line, key[1] + 1, table + key[0], found)
        new_line = line
        for path, start, end in reversed(found):
            quantity = _expected_quantity(path)
            if quantity is None or quantity not in outcome.results[name]:
                continue
            expectation = by_name[name].expect.get(quantity)
            got = outcome.results[name][quantity]
            if expectation is None or expectation.source or not _writable_result(got):
                continue
            if not _needs_update(expectation, got):
                continue
            new_line = new_line[:start] + _toml_scalar(outcome.results[name][quantity]) + new_line[end:]
        if new_line != line:
            changes.append(f"-{line.rstrip()}\n+{new_line.rstrip()}")
            lines[i] = new_line
    new_text = "".join(lines)
    _verify_update(manifest, new_text, entries, outcome)
    return new_text, changes


def _verify_update(manifest: Path, new_text: str, entries: list[Entry], outcome: CheckOutcome) -> None:
    try:
        rewritten = tomllib.loads(new_text)["entry"]
    except (tomllib.TOMLDecodeError, KeyError) as err:
        raise ManifestError(f"{manifest}: the updated manifest would not parse ({err}); nothing written") from None
    missed = []
    for entry, item in zip(entries, rewritten, strict=True):
        got = outcome.results.get(entry.name, {})
        for quantity, expectation in entry.expect.items():
            if expectation.source or quantity not in got or not _writable_result(got[quantity]):
                continue
            if not _needs_update(expectation, got[quantity]):
                continue
            spec = item["expect"][quantity]
            value = spec["value"] if isinstance(spec, dict) else spec
            wanted = got[quantity]
            if isinstance(wanted, bool) or isinstance(value, bool):
                same = isinstance(value, bool) and value == bool(wanted)
            else:
                same = float(value) == float(wanted)
            if not same:
                missed.append(f"{entry.name!r} {quantity}")
    if missed:
        raise ManifestError(
            f"{manifest}: cannot rewrite the expected value of {', '.join(missed)} (write it as "
            "Q = { value = ... } in [entry.expect]); nothing written"
        )
