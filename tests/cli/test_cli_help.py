"""Every command's --help at 80 columns: units in brackets, whole option names, -h, no <bool>.

The commands are walked from the typer app itself, so a command added later is covered too.
"""

from __future__ import annotations

import re

import pytest
import typer
from typer.testing import CliRunner

from lugretool.cli import app

UNIT = re.compile(r"\[[^\]]+\]")


def _commands(command, path: tuple[str, ...] = ()):
    """(path, command) of the app and every sub-command, from typer's click command tree."""
    yield path, command
    if hasattr(command, "commands"):
        for name, sub in command.commands.items():
            yield from _commands(sub, (*path, name))


COMMANDS = list(_commands(typer.main.get_command(app)))


def _flat(text: str) -> str:
    return " ".join(text.split())


def test_every_registered_command_is_walked():
    names = {" ".join(path) for path, _ in COMMANDS}
    assert {"simulate", "replay", "check", "params show", "identify friction", "logs info"} <= names


@pytest.mark.parametrize("path,command", COMMANDS, ids=[" ".join(p) or "lugretool" for p, _ in COMMANDS])
def test_help_keeps_units_and_option_names_at_80_columns(path, command):
    runner = CliRunner()
    result = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "80"})
    assert result.exit_code == 0, result.output
    text = result.output
    assert max(len(line) for line in text.splitlines()) <= 80
    flat = _flat(text)
    for param in command.params:
        if param.param_type_name != "option" or param.hidden:
            continue
        for name in [*param.opts, *param.secondary_opts]:
            assert re.search(rf"(^|[\s,]){re.escape(name)}([\s,/]|$)", text), f"{name} cut from {' '.join(path)}"
        for unit in UNIT.findall(param.help or ""):
            assert _flat(unit) in flat, f"{unit} of {param.opts[0]} lost from {' '.join(path)} --help"
    assert "<bool>" not in text
    short = runner.invoke(app, [*path, "-h"], env={"COLUMNS": "80"})
    assert short.exit_code == 0 and short.output == text


def test_window_help_names_its_unit():
    """The issue's example: "Window of the statistics ." lost its [s]."""
    result = CliRunner().invoke(app, ["replay", "--help"], env={"COLUMNS": "80"})
    assert "Window of the statistics [s]." in result.output
    assert "--compensation-start" in result.output and "--ignore-log-parameters" in result.output


SHARED = ("--map", "--unit", "--mapping", "--workers", "--jobs", "--ignore-crc", "--preset", "--report")


def test_shared_options_have_one_definition():
    """An option that several commands take has the same flags and help on each
    (lugretool/cli/options.py defines it once); --out is -o everywhere and its help says
    whether it is a file (identify) or a directory."""
    seen: dict[str, tuple] = {}
    for path, command in COMMANDS:
        for param in getattr(command, "params", []):
            if param.param_type_name != "option":
                continue
            name = next((n for n in param.opts if n.startswith("--")), "")
            if name in SHARED:
                found = (tuple(sorted(param.opts)), param.help)
                assert seen.setdefault(name, found) == found, f"{name} of {' '.join(path)} differs"
            if name == "--out":
                assert "-o" in param.opts, " ".join(path)
                kind = "file" if path[0] == "identify" else "directory"
                assert kind in (param.help or "").lower(), (path, param.help)
    assert set(seen) == set(SHARED)


def test_debug_shows_the_traceback_behind_an_error(tmp_path):
    missing = str(tmp_path / "missing.toml")
    plain = CliRunner().invoke(app, ["params", "show", missing])
    assert plain.exit_code == 1 and "error: " in plain.output and "Traceback" not in plain.output
    debug = CliRunner().invoke(app, ["--debug", "params", "show", missing])
    assert debug.exit_code == 1
    assert "Traceback (most recent call last)" in debug.output and "ParameterError" in debug.output
    assert debug.output.rstrip().splitlines()[-1] == plain.output.rstrip().splitlines()[-1]
