"""The monitor loop: follow a recording, step the observer over what lands, fire the alarms,
and return replay's result when the recording ends.

The loop polls the file (or the bag directory) every 0.05 s while it grows and backs off to
0.2 s while it does not: no busy waiting, and a chunk is read within 0.2 s of landing (inotify
is not used: a bounded poll works the same on every file system, network mounts included). It
stops when the recording is finished (the MCAP footer, or a complete ``metadata.yaml`` of a
bag), after ``idle`` seconds without growth, or when ``stop()`` says so (the command line's
first Ctrl-C): then every message read so far is used and the outcome says it was interrupted.
The outputs are written from the outcome by
:func:`lugretool.report.replayreport.write_monitor_report`, the same files as
:func:`~lugretool.report.replayreport.write_replay_report` writes for ``replay``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from lugretool._io import json_safe
from lugretool.errors import LogError, UsageError
from lugretool.monitor.follow import BagFollower, McapFollower
from lugretool.monitor.live import LiveReplay, LiveStatus
from lugretool.monitor.rules import Alarm, Rule
from lugretool.params import ADAPTATION_LAWS, Controller, Setup
from lugretool.replay.statistics import ReplayResult
from lugretool.results import ResultMethods

#: poll interval [s] while the recording grows, and the longest one while it does not
POLL_FAST, POLL_SLOW = 0.05, 0.2


class MonitorView(Protocol):
    """What a monitor shows while it runs (a class that derives from it shows nothing where
    it does not override a method; :data:`SILENT` shows nothing at all).

    ``phase(message)`` is a line of its own (following, recording finished); ``status(status)``
    where the monitor stands, after each poll; ``alarm(alarm)`` an alarm that fired. The
    command line's view is :class:`lugretool.cli.monitor.ConsoleView`.
    """

    def phase(self, message: str) -> None:
        """Say one line."""
        return None

    def status(self, status: LiveStatus) -> None:
        """Where the monitor stands (after each poll)."""
        return None

    def alarm(self, alarm: Alarm) -> None:
        """An alarm fired."""
        return None


class _Silent(MonitorView):
    """Shows nothing: the library stays silent."""


SILENT: MonitorView = _Silent()


@dataclass
class MonitorOutcome(ResultMethods):
    """What a monitor of one recording found: the replay result of each law (those of an
    offline replay of the finished recording), the alarms, and how the recording ended."""

    #: law -> result, in the order of the laws (as :class:`~lugretool.replay.ReplayOutcome`
    #: holds them for one log)
    results: dict[str, ReplayResult]
    alarms: list[Alarm]
    #: "finished", "idle" (no growth for ``idle`` seconds) or "interrupted"
    stopped: str
    #: where the readable part of the recording ends, as ``lugretool logs recover`` says it
    recording: str
    #: the recording has its footer (a bag: its complete metadata.yaml)
    finished: bool
    #: the observer's live outputs were the whole replay's (else it ran again at the end)
    live: bool
    notices: list = field(default_factory=list)
    #: the recording followed
    path: Path = Path()
    #: the files written for it (:func:`lugretool.report.replayreport.write_monitor_report`)
    files: list[Path] = field(default_factory=list)

    @property
    def result(self) -> ReplayResult:
        """The result of the first law (the only one without ``laws``)."""
        return next(iter(self.results.values()))

    @property
    def interrupted(self) -> bool:
        return self.stopped == "interrupted"

    def summary(self) -> str:
        """How the recording ended, the final estimates of each law and the alarms."""
        lines = [self.recording]
        for result in self.results.values():
            lines.append(result.summary())
        count = len(self.alarms)
        lines.append(f"{count} alarm{'' if count == 1 else 's'} fired" if count else "no alarm fired")
        return "\n".join(lines)

    def to_pandas(self) -> Any:
        """The alarms: one row each (time [s], rule, kind, value, threshold, window, mode, law)."""
        import pandas as pd

        columns = ["time", "rule", "kind", "value", "threshold", "window", "mode", "law", "log", "log_time_ns"]
        return pd.DataFrame([a.to_json() for a in self.alarms], columns=columns)


def follower_for(path: Path, clock: Callable[[], float], ignore_crc: bool = False) -> McapFollower | BagFollower:
    """An MCAP file, or a rosbag2 directory (also one that does not exist yet)."""
    if path.is_dir() or (not path.exists() and path.suffix.lower() != ".mcap"):
        return BagFollower(path, clock, ignore_crc)
    if path.suffix.lower() != ".mcap":
        raise UsageError(f"{path}: monitor follows MCAP files and rosbag2 directories, not {path.suffix!r} files")
    return McapFollower(path, ignore_crc)


def _pieces(follower: McapFollower | BagFollower, final: bool = False) -> list:
    if isinstance(follower, BagFollower):
        return [(f.scan, blocks) for f, blocks in follower.poll(final)]
    blocks = follower.poll(final)
    return [(follower.scan, blocks)] if blocks else []


def _started(follower: McapFollower | BagFollower) -> bool:
    if isinstance(follower, BagFollower):
        return any(f.started for f in follower.files)
    return follower.started


def _metadata(follower: McapFollower | BagFollower) -> list:
    if isinstance(follower, BagFollower):
        return [m for f in follower.files for m in f.scan.metadata]
    return list(follower.scan.metadata)


def _never() -> bool:
    return False


def monitor_log(
    log: str | Path,
    setup: Setup,
    *,
    laws: Sequence[str] | None = None,
    controller: str | Path | Controller | None = None,
    mapping: Any = None,
    window: float = 15.0,
    use_log_parameters: bool = True,
    schedule: tuple[float | None, float | None] | None = None,
    leakage_rate: float | None = None,
    deadzone_width: float | None = None,
    upper_bounds: tuple[float, float, float] | None = None,
    ignore_crc: bool = False,
    rules: Sequence[Rule] = (),
    alarms: str | Path | None = None,
    idle: float | None = None,
    view: MonitorView = SILENT,
    stop: Callable[[], bool] = _never,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> MonitorOutcome:
    """Follow the recording ``log`` (an MCAP file being written, or a rosbag2 directory),
    replay it live with each of ``laws`` as :func:`lugretool.replay.replay_logs` replays the
    finished file, judge ``rules`` on each statistics window, and return the results when it
    ends.

    The results equal those of ``replay_logs([log], setup, ...)`` on the finished recording,
    bit for bit, and :func:`lugretool.report.replayreport.write_monitor_report` writes the same
    files as ``write_replay_report`` does for it.

    Parameters
    ----------
    log : path
        The MCAP file or rosbag2 directory being recorded (it may not exist yet).
    setup : Setup
        Parameters for what the recording does not carry (and, with ``use_log_parameters``
        False, for everything).
    laws : sequence of str, optional
        Adaptation laws to replay it with, side by side (default: the controller's own).
    controller : path or Controller, optional
        A controller parameter file, or a :class:`~lugretool.params.Controller`, that replaces
        the controller the recording carries.
    mapping : optional
        Channel mapping, as for :func:`lugretool.logs.read_log`.
    window : float
        Window of the statistics and of the alarm rules. [s]
    use_log_parameters : bool
        Use the parameters the recording carries.
    schedule : (float or None, float or None), optional
        Compensation and adaptation start [s] of a recording without a ``mode`` channel.
    leakage_rate : float, optional
        Rate of the leakage law. [1/s]
    deadzone_width : float, optional
        Width of the deadzone law on ``|s|``. [m/s]
    upper_bounds : (float, float, float), optional
        Upper bounds of sigma0_hat [N/m], sigma1_hat and sigma2_hat [N s/m] (projection law).
    ignore_crc : bool
        Read past CRC mismatches and damaged records, as ``replay_logs`` does; without it they
        stop the monitor with a :class:`~lugretool.errors.DamagedLogError`.
    rules : sequence of Rule
        Alarm rules (:func:`lugretool.monitor.load_rules`), judged on each window of each law.
    alarms : path, optional
        Each alarm is appended to this file as one JSON line, and flushed, as it fires (the
        monitor's own product, read by a dashboard while the monitor runs).
    idle : float, optional
        Stop after that long without growth (default: wait). [s]
    view : MonitorView
        What shows the phases, the status after each poll and the alarms.
    stop : callable
        Asked between polls; True stops the monitor as an interruption (the command line's
        first Ctrl-C). The library installs no signal handler.
    clock, sleep : callable
        The time [s] and the wait between polls (replaced in tests).
    """
    path = Path(log)
    source = str(path)
    if idle is not None and not idle > 0:
        raise UsageError(f"idle time {idle:g} s must be > 0")
    law_list = list(laws) if laws else [None]
    for law in law_list:
        if law is not None and law not in ADAPTATION_LAWS:
            raise UsageError(f"unknown adaptation law {law!r}; expected one of {', '.join(ADAPTATION_LAWS)}")
    if window <= 0:
        raise UsageError(f"window {window:g} s must be > 0")
    if isinstance(controller, str | Path):
        from lugretool.params import load_setup

        controller = load_setup(controller, base=setup).controller
    law_options = {
        k: v
        for k, v in (("leakage_rate", leakage_rate), ("deadzone_width", deadzone_width), ("upper_bounds", upper_bounds))
        if v is not None
    }
    follower = follower_for(path, clock, ignore_crc)
    live = LiveReplay(
        source,
        setup,
        mapping=mapping,
        controller_override=controller,
        schedule=schedule,
        use_log_parameters=use_log_parameters,
        laws=law_list,
        law_options=law_options,
        window=window,
        rules=list(rules),
    )
    sink = open(alarms, "a", encoding="utf-8") if alarms is not None else None  # noqa: SIM115

    def fire(fired: list[Alarm]) -> None:
        for alarm in fired:
            view.alarm(alarm)
            if sink is not None:
                sink.write(json.dumps(json_safe(alarm.to_json()), allow_nan=False) + "\n")
                sink.flush()

    try:
        stopped = _follow(follower, live, fire, idle, view, stop, clock, sleep)
        if not _started(follower):
            raise LogError(f"{path}: no such file or directory (it did not appear while the monitor waited)")
        if not follower.finished:
            for scan, blocks in _pieces(follower, final=True):
                live.add(scan, blocks, _metadata(follower))
        fire(live.advance(final=True))
        view.phase(f"{'recording finished' if follower.finished else 'stopped'}: {follower.describe()}")
        results, same, notices = live.finish()
    finally:
        follower.close()
        if sink is not None:
            sink.close()
    return MonitorOutcome(results, live.alarms, stopped, follower.describe(), follower.finished, same, notices, path)


def _follow(
    follower: McapFollower | BagFollower,
    live: LiveReplay,
    fire: Callable[[list[Alarm]], None],
    idle: float | None,
    view: MonitorView,
    asked: Callable[[], bool],
    clock: Callable[[], float],
    sleep: Callable[[float], None],
) -> str:
    """Poll until the recording is finished, stands still for ``idle`` seconds or ``asked()``."""
    interval = POLL_FAST
    last_growth = clock()
    waiting = True
    view.phase(f"following {follower.path if isinstance(follower, McapFollower) else follower.directory}")
    while True:
        pieces = _pieces(follower)
        metadata = _metadata(follower) if pieces else []
        for scan, blocks in pieces:
            live.add(scan, blocks, metadata)
        fire(live.advance())
        if waiting and live.inputs is not None:
            waiting = False
            view.phase("replaying")
        view.status(live.status())
        if follower.finished:
            return "finished"
        if asked():
            return "interrupted"
        now = clock()
        if follower.grew or pieces:
            last_growth, interval = now, POLL_FAST
        else:
            interval = min(interval * 1.5, POLL_SLOW)
        if idle is not None and now - last_growth >= idle:
            return "idle"
        sleep(interval)
        if asked():
            return "interrupted"
