"""What the command line shows of its options: plain metavars in the help, the values an option
completes to, and the completion script of the shell asked for.

Every group of the app is a :class:`Group`. Its commands show ``LOG...`` and ``<text>`` where
typer would show ``{LOG...}...`` and ``<list[str]>`` (:func:`plain_metavars`), and
``--show-completion SHELL`` / ``--install-completion SHELL`` take the shell named after them
(bare, they detect the current shell, as typer's do). The ``complete_*`` functions are the
``autocompletion`` of the options whose values are a fixed set; they import the library only
when a shell asks.
"""

from __future__ import annotations

import types
from collections.abc import Callable, Sequence
from typing import Any

import typer
from typer.core import TyperArgument, TyperGroup, TyperOption

from lugretool.cli.coercion import install as _install_plain
from lugretool.cli.coercion import plain_coercion

#: shells with a completion script (typer's); tcsh has none
SHELLS = ("bash", "zsh", "fish", "powershell", "pwsh")
_COMPLETION_OPTIONS = ("--show-completion", "--install-completion")
_WORDS = {"str": "text", "path": "path", "int": "int", "float": "float"}


def _plain_label(label: str) -> str:
    """``<list[str]>`` -> ``<text>``, ``<list[Path]>`` -> ``<path>``, ``<str>`` -> ``<text>``."""
    inner = label[1:-1] if label.startswith("<") and label.endswith(">") else label
    if inner.startswith("list[") and inner.endswith("]"):
        inner = inner[5:-1]
    return f"<{_WORDS.get(inner.lower(), inner)}>"


def plain_metavars(command: Any) -> Any:
    """Give ``command``'s parameters (in place; each instance, not the classes) the help
    typer would show with Python's types and braces: arguments read ``LOG...`` (``[LOG]``
    when optional) in the usage and the arguments' list, types read ``<text>``, ``<path>``,
    never ``<list[str]>``. Returns ``command``."""
    for param in getattr(command, "params", []):
        if getattr(param, "_plain", False):
            continue
        if isinstance(param, TyperArgument | TyperOption):
            shown = param.display_type

            def display_type(self: Any, ctx: Any, shown: Callable[[Any], str | None] = shown) -> str | None:
                label = shown(ctx)
                return _plain_label(label) if label else label

            param.display_type = types.MethodType(display_type, param)  # type: ignore[method-assign]
        if isinstance(param, TyperArgument):
            name = (param.metavar or param.name or "").rstrip(".").upper()
            more = "..." if param.nargs != 1 else ""
            usage = f"{name}{more}" if param.required else f"[{name}]{more}"
            param._usage_display_name = types.MethodType(lambda self, u=usage: u, param)  # type: ignore[method-assign]
            param._rich_display_name = types.MethodType(lambda self, n=f"{name}{more}": n, param)  # type: ignore[method-assign]
        param._plain = True
    return command


class Group(TyperGroup):
    """A typer group whose commands show plain metavars, convert their values without pydantic
    where that is plain (:func:`lugretool.cli.coercion.plain_coercion`) and whose completion
    options take the shell to print or install the script of."""

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        return plain_coercion(plain_metavars(super().get_command(ctx, cmd_name)))

    def get_params(self, ctx: Any) -> list[Any]:
        plain_metavars(self)
        params = _install_plain(super().get_params(ctx))
        for param in params:
            if not isinstance(param, TyperOption):
                continue
            if param.name == "show_completion":
                param.help = (
                    "Print the completion script of SHELL (bash, zsh, fish, powershell, pwsh; default: the "
                    "current shell), e.g. --show-completion zsh."
                )
            elif param.name == "install_completion":
                param.help = "Install completion for SHELL (as --show-completion; default: the current shell)."
        return params

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        for index, arg in enumerate(args[:-1]):
            if arg in _COMPLETION_OPTIONS and not args[index + 1].startswith("-"):
                shell = args[index + 1]
                if shell not in self.commands:
                    _completion(ctx, arg, shell)
        return super().parse_args(ctx, args)


def _completion(ctx: Any, option: str, shell: str) -> None:
    """Print (``--show-completion``) or install the completion script of ``shell``; exit 0, or 2
    for a shell without a script."""
    from typer import _completion_shared

    if shell not in SHELLS:
        raise typer.BadParameter(
            f"{shell!r} has no completion script; there are scripts for {', '.join(SHELLS)}", ctx=ctx, param_hint=option
        )
    prog_name = ctx.find_root().info_name or "lugretool"
    complete_var = "_{}_COMPLETE".format(prog_name.replace("-", "_").upper())
    if option == "--show-completion":
        typer.echo(
            _completion_shared.get_completion_script(prog_name=prog_name, complete_var=complete_var, shell=shell)
        )
    else:
        installed, path = _completion_shared.install(shell=shell, prog_name=prog_name, complete_var=complete_var)
        typer.echo(f"{installed} completion installed in {path}; it takes effect in a new shell")
    raise typer.Exit(0)


# ------------------------------------------------------------------------------ option values


def _matching(values: Sequence[str], incomplete: str) -> list[str]:
    return [value for value in values if value.startswith(incomplete)]


def _listed(values: Sequence[str], incomplete: str) -> list[str]:
    """Completion of a comma-separated list: the values after the last comma, each with the
    part before it."""
    head, comma, last = incomplete.rpartition(",")
    given = set(head.split(",")) if comma else set()
    prefix = head + comma
    return [prefix + value for value in values if value.startswith(last) and value not in given]


def complete_scenario(incomplete: str) -> list[str]:
    from lugretool.sim.scenarios import SCENARIOS

    return _matching(SCENARIOS, incomplete)


def complete_trajectory(incomplete: str) -> list[str]:
    from lugretool.sim.scenarios import TRAJECTORIES

    return _matching(TRAJECTORIES, incomplete)


def complete_law(incomplete: str) -> list[str]:
    from lugretool.params import ADAPTATION_LAWS

    return _matching(ADAPTATION_LAWS, incomplete)


def complete_laws(incomplete: str) -> list[str]:
    from lugretool.params import ADAPTATION_LAWS

    return _listed(ADAPTATION_LAWS, incomplete)


def complete_preset(incomplete: str) -> list[str]:
    from lugretool.params.presets import NAMES

    return _matching(NAMES, incomplete)


def complete_scheduler(incomplete: str) -> list[str]:
    return _matching(("local", "serial", "tcp://"), incomplete)


def complete_log_format(incomplete: str) -> list[str]:
    from lugretool.sim.protocol import LOG_FORMATS

    return _matching(tuple(LOG_FORMATS), incomplete)


def complete_levels(incomplete: str) -> list[str]:
    from lugretool.validate import LEVELS

    return _listed(LEVELS, incomplete)


def complete_friction_model(incomplete: str) -> list[str]:
    return _matching(("lugre", "static"), incomplete)


def complete_noise(incomplete: str) -> list[str]:
    return _matching(("log", "off"), incomplete)


def complete_method(incomplete: str) -> list[str]:
    from lugretool.identify.friction import METHODS

    return _matching(METHODS, incomplete)


def complete_drive(incomplete: str) -> list[str]:
    from lugretool.identify.drive import DRIVES

    return _matching(DRIVES, incomplete)


def complete_gain_set(incomplete: str) -> list[str]:
    return _listed(("all", "1", "2", "3", "4", "5"), incomplete)
