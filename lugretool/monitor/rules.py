"""Alarm rules: conditions over the statistics windows of a replay, read from a TOML file.

A rules file holds ``[[rule]]`` tables; each has a ``name``, a ``kind`` and the keys of its
kind (``examples/monitor/rules.toml`` shows every kind with comments):

- ``rise``: the window mean of ``estimate`` over the mean of the window before it (of the
  modes the rule looks at) is above ``factor`` [1];
- ``at_bound``: ``estimate`` reaches its lower or upper bound within the window (the bounds of
  the law replayed; the paper law has lower bounds only);
- ``saturation``: the share of the window's samples with ``|valve_command| >= command``
  (default 1) is above ``share`` [1];
- ``friction_gap``: rms(friction_hat - measured friction) over the window is above ``level`` [N];
- ``tracking_error``: the rms (``statistic = "rms"``, the default) or peak (``"peak"``) of
  position_ref - position over the window is above ``level`` [m].

``modes`` (default ``["adaptive"]``) lists the compensation modes whose windows the rule looks
at (``"no compensation"``, ``"fixed estimates"``, ``"adaptive"``). A rule fires when its
condition holds in a window and did not in the window before it (of its modes), so a
condition that lasts is one alarm, not one per window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import read_toml
from lugretool.control import Mode
from lugretool.errors import LogError, UsageError
from lugretool.replay.kernel import ESTIMATES
from lugretool.replay.schedule import MODE_NAMES

KINDS = ("rise", "at_bound", "saturation", "friction_gap", "tracking_error")
#: the keys of each kind besides name, kind and modes: (key, required)
_KEYS: dict[str, tuple[tuple[str, bool], ...]] = {
    "rise": (("estimate", True), ("factor", True)),
    "at_bound": (("estimate", True),),
    "saturation": (("share", True), ("command", False)),
    "friction_gap": (("level", True),),
    "tracking_error": (("level", True), ("statistic", False)),
}
_MODES = {name: int(mode) for mode, name in MODE_NAMES.items()}


class RulesError(UsageError):
    """A rules file that cannot be used (exit 2)."""


@dataclass(frozen=True)
class Rule:
    """One alarm rule (see the module docstring for the kinds).

    Attributes
    ----------
    name : str
        What the alarm is called.
    kind : str
        One of :data:`KINDS`.
    threshold : float
        ``factor`` [1], ``share`` [1], or ``level`` [N] (friction_gap) or [m] (tracking_error);
        NaN for at_bound, whose threshold is the bound.
    estimate : str
        ``sigma0_hat``, ``sigma1_hat`` or ``sigma2_hat`` (rise, at_bound), else ``""``.
    modes : tuple
        The compensation modes (integers of :class:`lugretool.control.Mode`) looked at.
    statistic : str
        ``rms`` or ``peak`` (tracking_error).
    command : float
        |valve_command| from which a sample counts as saturated. [1]
    """

    name: str
    kind: str
    threshold: float = math.nan
    estimate: str = ""
    modes: tuple[int, ...] = (int(Mode.ADAPTIVE),)
    statistic: str = "rms"
    command: float = 1.0


def _number(value: Any, where: str, low: float, high: float = math.inf, low_open: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RulesError(f"{where} must be a number, got {value!r}")
    x = float(value)
    below = x <= low if low_open else x < low
    if not math.isfinite(x) or below or x > high:
        bound = f"> {low:g}" if low_open else f">= {low:g}"
        upper = f" and <= {high:g}" if math.isfinite(high) else ""
        raise RulesError(f"{where} must be a finite number {bound}{upper}, got {value!r}")
    return x


def parse_rules(data: dict, where: str) -> list[Rule]:
    """The rules of a parsed rules file; errors name the file, the rule and the key."""
    unknown = sorted(set(data) - {"rule"})
    if unknown:
        raise RulesError(f"{where}: unknown key {unknown[0]!r} (a rules file holds [[rule]] tables)")
    tables = data.get("rule", [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise RulesError(f"{where}: 'rule' must be an array of tables ([[rule]])")
    rules: list[Rule] = []
    for i, table in enumerate(tables):
        at = f"{where}: rule {i + 1}"
        name = table.get("name")
        if not isinstance(name, str) or not name.strip():
            raise RulesError(f"{at}: needs a name (a non-empty string)")
        at = f"{where}: rule {name!r}"
        if any(r.name == name for r in rules):
            raise RulesError(f"{at}: two rules have this name")
        kind = table.get("kind")
        if kind not in KINDS:
            raise RulesError(f"{at}: kind {kind!r} is not one of {', '.join(KINDS)}")
        keys = dict(_KEYS[kind])
        extra = sorted(set(table) - {"name", "kind", "modes", *keys})
        if extra:
            raise RulesError(f"{at}: unknown key {extra[0]!r} for kind {kind!r} (keys: {', '.join(keys)}, modes)")
        for key, required in keys.items():
            if required and key not in table:
                raise RulesError(f"{at}: kind {kind!r} needs {key!r}")
        values: dict[str, Any] = {}
        if "estimate" in keys:
            if table["estimate"] not in ESTIMATES:
                raise RulesError(f"{at}: estimate {table['estimate']!r} is not one of {', '.join(ESTIMATES)}")
            values["estimate"] = table["estimate"]
        if kind == "rise":
            values["threshold"] = _number(table["factor"], f"{at}: factor", 0.0)
        elif kind == "saturation":
            values["threshold"] = _number(table["share"], f"{at}: share", 0.0, 1.0, low_open=False)
            if "command" in table:
                values["command"] = _number(table["command"], f"{at}: command", 0.0)
        elif kind in ("friction_gap", "tracking_error"):
            values["threshold"] = _number(table["level"], f"{at}: level", 0.0, low_open=False)
        if kind == "tracking_error" and "statistic" in table:
            if table["statistic"] not in ("rms", "peak"):
                raise RulesError(f"{at}: statistic {table['statistic']!r} is not rms or peak")
            values["statistic"] = table["statistic"]
        if "modes" in table:
            modes = table["modes"]
            if not isinstance(modes, list) or not modes or any(m not in _MODES for m in modes):
                raise RulesError(f"{at}: modes must be a non-empty list of {', '.join(repr(m) for m in _MODES)}")
            values["modes"] = tuple(_MODES[m] for m in modes)
        rules.append(Rule(name=name, kind=kind, **values))
    return rules


def load_rules(path: str | Path) -> list[Rule]:
    """The rules of a TOML rules file."""
    return parse_rules(read_toml(path, error=RulesError, what="rules file"), str(path))


def check_rules(rules: list[Rule], names: Any, has_measured_friction: bool, source: str) -> None:
    """Raise ``LogError`` when a rule needs a channel the log does not have."""
    for rule in rules:
        if rule.kind == "saturation" and "valve_command" not in names:
            raise LogError(f"{source}: rule {rule.name!r} needs the channel 'valve_command', which the log has not")
        if rule.kind == "friction_gap" and not has_measured_friction:
            raise LogError(
                f"{source}: rule {rule.name!r} needs the measured friction: the log has neither 'force' nor "
                "'pressure_1' and 'pressure_2'"
            )


@dataclass(frozen=True)
class Alarm:
    """A rule that fired in a window.

    Attributes
    ----------
    time : float
        End of the window, from the log's first sample. [s]
    value : float
        What the rule measured (its unit is the threshold's). [1], [N] or [m]
    threshold : float
        What it was compared with. [1], [N] or [m]
    window : tuple of float
        Start and end of the window. [s]
    """

    time: float
    rule: str
    kind: str
    value: float
    threshold: float
    window: tuple[float, float]
    mode: str
    log: str
    time_ns: int = 0
    #: the adaptation law of the observer the window is of
    law: str = ""

    def to_json(self) -> dict:
        """The alarm's JSON line (``time`` and ``window`` [s] from the first sample,
        ``log_time_ns`` the log time of the window's end [ns])."""
        return {
            "time": self.time,
            "rule": self.rule,
            "kind": self.kind,
            "value": self.value,
            "threshold": self.threshold,
            "window": list(self.window),
            "mode": self.mode,
            "law": self.law,
            "log": self.log,
            "log_time_ns": self.time_ns,
        }

    def describe(self) -> str:
        """The alarm's line on the terminal."""
        what = {
            "rise": "window mean over the one before",
            "at_bound": "at its bound",
            "saturation": "share of saturated samples",
            "friction_gap": "rms(friction_hat - measured) [N]",
            "tracking_error": "tracking error [m]",
        }[self.kind]
        return (
            f"alarm: {self.rule} at t = {self.time:.6g} s: {what} {self.value:.6g} (threshold "
            f"{self.threshold:.6g}) over {self.window[0]:.6g}-{self.window[1]:.6g} s ({self.mode}, {self.law} law)"
        )


@dataclass
class RuleState:
    """What a rule remembers from window to window."""

    previous_mean: float | None = None
    holding: bool = False
    fired: list[Alarm] = field(default_factory=list)


def rule_value(rule: Rule, stats: dict, columns: dict[str, np.ndarray], a: int, b: int, bounds: dict) -> tuple:
    """(value, threshold, holds) of ``rule`` in the window [a, b) whose statistics are
    ``stats``; ``columns``: the replay inputs; ``bounds``: (lower, upper) per estimate."""
    if rule.kind == "at_bound":
        lower, upper = bounds[rule.estimate]
        low, high = stats[rule.estimate]["min"], stats[rule.estimate]["max"]
        if low <= lower:
            return low, lower, True
        return high, upper, bool(high >= upper)
    if rule.kind == "saturation":
        share = float(np.mean(np.abs(columns["valve_command"][a:b]) >= rule.command))
        return share, rule.threshold, share > rule.threshold
    if rule.kind == "friction_gap":
        gap = stats["friction_rms_gap"]
        return gap, rule.threshold, gap > rule.threshold
    if rule.kind == "tracking_error":
        e = columns["position_ref"][a:b] - columns["position"][a:b]
        v = float(np.sqrt(np.mean(e * e))) if rule.statistic == "rms" else float(np.max(np.abs(e)))
        return v, rule.threshold, v > rule.threshold
    raise ValueError(rule.kind)  # rise is judged in evaluate


def evaluate(
    rules: list[Rule],
    states: dict[str, RuleState],
    stats: dict,
    columns: dict[str, np.ndarray],
    a: int,
    b: int,
    bounds: dict,
    log: str,
    t0_ns: int,
    law: str = "",
) -> list[Alarm]:
    """The alarms of one final window of the observer with ``law``; ``states`` carries each
    rule from window to window."""
    alarms = []
    mode = int(stats["mode"])
    for rule in rules:
        if mode not in rule.modes:
            continue
        state = states.setdefault(rule.name, RuleState())
        if rule.kind == "rise":
            mean = stats[rule.estimate]["mean"]
            previous, state.previous_mean = state.previous_mean, mean
            if previous is None or not previous > 0:
                state.holding = False
                continue
            value, threshold, holds = mean / previous, rule.threshold, mean / previous > rule.threshold
        else:
            value, threshold, holds = rule_value(rule, stats, columns, a, b, bounds)
        if holds and not state.holding:
            alarm = Alarm(
                time=stats["stop"],
                rule=rule.name,
                kind=rule.kind,
                value=float(value),
                threshold=float(threshold),
                window=(stats["start"], stats["stop"]),
                mode=MODE_NAMES[Mode(mode)],
                log=log,
                time_ns=t0_ns,
                law=law,
            )
            state.fired.append(alarm)
            alarms.append(alarm)
        state.holding = bool(holds)
    return alarms
