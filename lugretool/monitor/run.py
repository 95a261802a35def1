"""The monitor loop: follow a recording, step the observer over what lands, fire the alarms,
and write replay's outputs when the recording ends.

The loop polls the file (or the bag directory) every 0.05 s while it grows and backs off to
0.2 s while it does not: no busy waiting, and a chunk is read within 0.2 s of landing. It stops
when the recording is finished (the MCAP footer, or a complete ``metadata.yaml`` of a bag),
after ``idle`` seconds without growth, or on Ctrl-C (SIGINT): then every message read so far is
used and the outputs are written, and the outcome says it was interrupted (the command exits
130). A second Ctrl-C stops at once, without outputs.
"""

from __future__ import annotations

import contextlib
import json
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from lugretool._io import json_safe
from lugretool.errors import LogError, UsageError
from lugretool.monitor.follow import BagFollower, McapFollower
from lugretool.monitor.live import LiveReplay, LiveStatus
from lugretool.monitor.rules import Alarm, Rule
from lugretool.params import Controller, Setup
from lugretool.replay.statistics import ReplayResult

#: poll interval [s] while the recording grows, and the longest one while it does not
POLL_FAST, POLL_SLOW = 0.05, 0.2


class MonitorView:
    """What a monitor shows while it runs; this one shows nothing (the library stays silent).

    ``phase(message)`` is a line of its own (following, recording finished, writing the
    outputs); ``status(status)`` where the monitor stands, after each poll; ``alarm(alarm)``
    an alarm that fired.
    """

    def phase(self, message: str) -> None:
        """Say one line."""

    def status(self, status: LiveStatus) -> None:
        """Where the monitor stands (after each poll)."""

    def alarm(self, alarm: Alarm) -> None:
        """An alarm fired."""


SILENT = MonitorView()


@dataclass
class MonitorOutcome:
    """What a monitor of one recording found and wrote."""

    result: ReplayResult
    files: list[Path]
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

    @property
    def interrupted(self) -> bool:
        return self.stopped == "interrupted"


def follower_for(path: Path, clock: Callable[[], float]) -> McapFollower | BagFollower:
    """An MCAP file, or a rosbag2 directory (also one that does not exist yet)."""
    if path.is_dir() or (not path.exists() and path.suffix.lower() != ".mcap"):
        return BagFollower(path, clock)
    if path.suffix.lower() != ".mcap":
        raise UsageError(f"{path}: monitor follows MCAP files and rosbag2 directories, not {path.suffix!r} files")
    return McapFollower(path)


def _pieces(follower, final: bool = False) -> list:
    if isinstance(follower, BagFollower):
        return [(f.scan, blocks) for f, blocks in follower.poll(final)]
    blocks = follower.poll(final)
    return [(follower.scan, blocks)] if blocks else []


def _started(follower) -> bool:
    if isinstance(follower, BagFollower):
        return any(f.started for f in follower.files)
    return follower.started


def _metadata(follower) -> list:
    if isinstance(follower, BagFollower):
        return [m for f in follower.files for m in f.scan.metadata]
    return list(follower.scan.metadata)


@contextlib.contextmanager
def _stop_on_interrupt() -> Iterator[Callable[[], bool]]:
    """While active, a first SIGINT only asks the loop to stop (checked between polls); a
    second one interrupts at once. Installed on the main thread only, and restored after."""
    asked = [False]
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return

    def handler(signum, frame):
        if asked[0]:
            raise KeyboardInterrupt
        asked[0] = True

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: asked[0]
    finally:
        signal.signal(signal.SIGINT, previous)


def monitor_log(
    path: str | Path,
    out: str | Path | None,
    setup: Setup,
    *,
    mapping=None,
    controller_override: Controller | None = None,
    schedule: tuple[float | None, float | None] | None = None,
    use_log_parameters: bool = True,
    law: str | None = None,
    law_options: dict | None = None,
    window: float = 15.0,
    rules: Sequence[Rule] = (),
    alarms_path: str | Path | None = None,
    idle: float | None = None,
    view: MonitorView = SILENT,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> MonitorOutcome:
    """Follow the recording ``path`` (an MCAP file being written, or a rosbag2 directory),
    replay it live with ``law`` as :func:`lugretool.replay.replay_logs` replays the finished
    file, judge ``rules`` on each statistics window, and write replay's outputs into ``out``
    when it ends.

    Each alarm goes to ``view`` and, as one JSON line, to ``alarms_path`` (appended and flushed
    as it fires). The outputs are bit-identical to those of ``replay_logs([path], out, ...)`` on
    the finished recording (``out`` None: none are written, the result is returned). ``idle``
    [s]: stop after that long without growth (default: wait).
    """
    path = Path(path)
    source = str(path)
    if idle is not None and not idle > 0:
        raise UsageError(f"idle time {idle:g} s must be > 0")
    follower = follower_for(path, clock)
    live = LiveReplay(
        source,
        setup,
        mapping=mapping,
        controller_override=controller_override,
        schedule=schedule,
        use_log_parameters=use_log_parameters,
        law=law,
        law_options=law_options,
        window=window,
        rules=list(rules),
    )
    sink = open(alarms_path, "a", encoding="utf-8") if alarms_path is not None else None  # noqa: SIM115

    def fire(alarms: list[Alarm]) -> None:
        for alarm in alarms:
            view.alarm(alarm)
            if sink is not None:
                sink.write(json.dumps(json_safe(alarm.to_json()), allow_nan=False) + "\n")
                sink.flush()

    try:
        stopped = _follow(follower, live, fire, idle, view, clock, sleep)
        if not _started(follower):
            raise LogError(f"{path}: no such file or directory (it did not appear while the monitor waited)")
        if not follower.finished:
            for scan, blocks in _pieces(follower, final=True):
                live.add(scan, blocks, _metadata(follower))
        fire(live.advance(final=True))
        view.phase(f"{'recording finished' if follower.finished else 'stopped'}: {follower.describe()}")
        result, same, notices = live.finish()
    finally:
        follower.close()
        if sink is not None:
            sink.close()
    files: list[Path] = []
    if out is not None:
        view.phase(f"writing the outputs under {out}")
        from lugretool.report.replayreport import write_replay_outputs

        files = write_replay_outputs({result.law: result}, Path(out))
    return MonitorOutcome(result, files, live.alarms, stopped, follower.describe(), follower.finished, same, notices)


def _follow(follower, live: LiveReplay, fire, idle, view: MonitorView, clock, sleep) -> str:
    """Poll until the recording is finished, stands still for ``idle`` seconds or Ctrl-C."""
    interval = POLL_FAST
    last_growth = clock()
    waiting = True
    view.phase(f"following {follower.path if isinstance(follower, McapFollower) else follower.directory}")
    with _stop_on_interrupt() as asked:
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
