"""What the help shows of option types, the values options complete to, and the completion
script of each shell.

Completion is asked the way the shells' scripts ask it: ``_LUGRETOOL_COMPLETE`` and the words
typed so far in the environment (bash's ``COMP_WORDS``/``COMP_CWORD``).
"""

from __future__ import annotations

import re

import pytest
import typer
from typer.testing import CliRunner

from lugretool.cli import app

runner = CliRunner()


def _commands(command, path=()):
    yield path
    for name, sub in getattr(command, "commands", {}).items():
        yield from _commands(sub, (*path, name))


PATHS = list(_commands(typer.main.get_command(app)))


@pytest.mark.parametrize("path", PATHS, ids=[" ".join(p) or "lugretool" for p in PATHS])
def test_help_shows_no_python_types_nor_braces(path):
    text = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "200"}).output
    assert not re.search(r"<list\[|<str>|<Path>|\{[^}]*\}|\.\.\.\.\.\.", text), text


def test_arguments_read_as_in_a_man_page():
    usage = {" ".join(p): runner.invoke(app, [*p, "--help"]).output.splitlines()[0] for p in PATHS}
    assert usage["validate"] == "Usage: lugretool validate [OPTIONS] LOG..."
    assert usage["replay"] == "Usage: lugretool replay [OPTIONS] LOG..."
    assert usage["sweep"] == "Usage: lugretool sweep [OPTIONS] SPEC"
    assert usage["logs convert"] == "Usage: lugretool logs convert [OPTIONS] IN OUT"
    text = runner.invoke(app, ["identify", "friction", "--help"], env={"COLUMNS": "200"}).output
    assert "-m, --map NAME=CHANNEL" in text and "--unit NAME=UNIT" in text and "LOG... <path>" in text


def _complete(words: str) -> list[str]:
    """bash's completion of the last word of ``words`` (empty after a trailing space)."""
    parts = words.split(" ")
    env = {"_LUGRETOOL_COMPLETE": "complete_bash", "COMP_WORDS": words, "COMP_CWORD": str(len(parts) - 1)}
    result = runner.invoke(app, [], prog_name="lugretool", env=env)
    return result.output.split()


@pytest.mark.parametrize(
    "words,expected",
    [
        ("lugretool simulate --scenario ", ["tracking", "friction-sweep", "valve-test", "presliding"]),
        ("lugretool simulate --scenario pre", ["presliding"]),
        ("lugretool simulate --trajectory ", ["sine", "step", "csv"]),
        ("lugretool simulate --log-format mcap", ["mcap", "mcap-float32", "mcap-json"]),
        ("lugretool replay log.mcap --law ", ["paper", "projection", "leakage", "deadzone"]),
        ("lugretool replay log.mcap --compare paper,le", ["paper,leakage"]),
        ("lugretool validate log.mcap --scheduler ", ["local", "serial", "tcp://"]),
        ("lugretool validate log.mcap --levels inverse,", ["inverse,pressure", "inverse,closed_loop"]),
        ("lugretool identify friction log.mcap --method ", ["plateau", "idim", "levels"]),
        ("lugretool params show --preset ", ["sobczyk2016", "sobczyk2016-rig"]),
    ],
)
def test_option_values_complete(words, expected):
    assert _complete(words) == expected


@pytest.mark.parametrize(
    "shell,marker",
    [
        ("bash", "complete -o default -F _lugretool_completion lugretool"),
        ("zsh", "#compdef lugretool"),
        ("fish", "complete --command lugretool"),
        ("powershell", "Register-ArgumentCompleter -Native -CommandName lugretool"),
    ],
)
def test_show_completion_prints_the_script_of_the_shell_named(shell, marker):
    result = runner.invoke(app, ["--show-completion", shell], prog_name="lugretool")
    assert result.exit_code == 0, result.output
    assert marker in result.stdout
    others = {"bash": "complete -o default", "zsh": "#compdef", "fish": "complete --command"}
    assert not any(text in result.stdout for name, text in others.items() if name != shell)


def test_show_completion_for_tcsh_says_there_is_no_script():
    result = runner.invoke(app, ["--show-completion", "tcsh"], prog_name="lugretool")
    assert result.exit_code == 2
    assert "'tcsh' has no completion script; there are scripts for bash, zsh, fish, powershell, pwsh" in result.stderr
