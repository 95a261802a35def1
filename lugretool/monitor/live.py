"""The replay of a recording in progress: the replay kernel stepped over each new piece of the
recording, its state carried from piece to piece, the statistics windows closed as they end,
and the alarm rules judged on each.

At the end the recording is brought onto the control grid by
:func:`lugretool.replay.inputs.prepare_inputs` itself, from the signals held, and compared with
the inputs the kernel was stepped over, bit for bit. When they are the same (every decision
taken on the way holds for the whole recording), the kernel's outputs are the offline replay's
and the result is built from them; otherwise (the time base or the sampling turned out other
than they looked, a parameter record arrived late) the kernel runs again over the whole
recording, as ``lugretool replay`` would, and the result says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lugretool.control import controller_vector, initial_observer_state
from lugretool.errors import LogError
from lugretool.logs.mcap.scanned import McapScan, MessageBlock
from lugretool.monitor.buffers import Growing
from lugretool.monitor.inputs import KERNEL_INPUTS, LiveInputs, Resample
from lugretool.monitor.rules import Alarm, Rule, RuleState, check_rules, evaluate
from lugretool.monitor.stream import LiveLog
from lugretool.monitor.windows import LiveWindows, window_statistics
from lugretool.params import Controller, Setup
from lugretool.replay.inputs import ReplayInputs, prepare_inputs, replay_setup
from lugretool.replay.kernel import ESTIMATES, OUTPUTS, controller_for_law, replay_kernel
from lugretool.replay.statistics import ReplayResult, replay_inputs, replay_result


@dataclass
class LiveStatus:
    """Where a monitor stands.

    Attributes
    ----------
    recorded : float
        Log time of the last sample every mapped channel has reached, from the first. [s]
    processed : float
        Log time of the last sample through the observer, from the first. [s]
    lag : float
        recorded - processed. [s]
    """

    recorded: float | None = None
    processed: float | None = None
    lag: float | None = None
    estimates: dict[str, float] = field(default_factory=dict)
    mode: int | None = None
    alarms: int = 0


class LiveKernel:
    """:func:`lugretool.replay.kernel.replay_kernel` over the rows of a :class:`LiveInputs` as
    they become final, with the observer state carried between calls."""

    def __init__(self, controller: Controller) -> None:
        self.controller = controller
        self.ctrl = controller_vector(controller)
        self.state = initial_observer_state(controller)
        self.out = Growing(width=len(OUTPUTS))

    @property
    def done(self) -> int:
        return len(self.out)

    def run(self, inputs: LiveInputs) -> None:
        a, b = self.done, inputs.ready
        if b <= a:
            return
        c = inputs.columns
        out = self.out.reserve(b - a)
        position, velocity, acceleration, position_ref, velocity_ref, acceleration_ref = (
            c[name].values[a:b] for name in KERNEL_INPUTS
        )
        replay_kernel(
            self.ctrl,
            inputs.modes.values[a:b],
            position,
            velocity,
            acceleration,
            position_ref,
            velocity_ref,
            acceleration_ref,
            self.state,
            out,
        )
        finite = np.all(np.isfinite(out), axis=1)
        if not np.all(finite):
            first = a + int(np.nonzero(~finite)[0][0])
            raise LogError(
                f"{inputs.source}: the observer diverged at t = {inputs.time.values[first]:.6g} s "
                f"with the {self.controller.law} law; check the controller parameters"
            )


class LiveReplay:
    """One or more laws over a recording in progress: :meth:`add` message blocks as they land,
    :meth:`advance` to step the observer of each law, :meth:`finish` at the end for the replay
    results."""

    def __init__(
        self,
        path: str,
        setup: Setup,
        *,
        mapping: Any = None,
        controller_override: Controller | None = None,
        schedule: tuple[float | None, float | None] | None = None,
        use_log_parameters: bool = True,
        laws: Sequence[str | None] = (None,),
        law_options: dict | None = None,
        window: float = 15.0,
        rules: list[Rule] | None = None,
    ) -> None:
        self.path = path
        self.setup = setup
        self.controller_override = controller_override
        self.schedule = schedule
        self.use_log_parameters = use_log_parameters
        self.laws = list(laws) or [None]
        self.law_options = dict(law_options or {})
        self.window = window
        self.rules = list(rules or [])
        self.log = LiveLog(path, mapping)
        self.inputs: LiveInputs | None = None
        #: one kernel per law, once the schedule is known
        self.kernels: list[LiveKernel] = []
        self.windows = LiveWindows(window)
        #: law -> rule name -> what the rule remembers
        self.states: dict[str, dict[str, RuleState]] = {}
        self.alarms: list[Alarm] = []
        #: windows up to this end [s] were judged before the last start-over: not again
        self.judged_until = -np.inf
        self._judged = -np.inf
        self.generation = -1
        self.parameters: dict | None = None
        self.resample = False

    def add(self, scan: McapScan, blocks: list[MessageBlock], metadata: list) -> None:
        """Take the message blocks of one file (see :meth:`LiveLog.add`)."""
        self.log.add(scan, blocks, metadata)

    def _controller(self, controller: Controller, law: str | None) -> Controller:
        """``controller`` with ``law`` and the law options, as ``replay_inputs`` makes it."""
        if law is not None or self.law_options:
            return controller_for_law(controller, law or controller.law, **self.law_options)
        return controller

    def _start(self) -> None:
        """(Re)start the inputs, the kernel and the windows from the first aligned sample."""
        if self.inputs is not None:
            self.judged_until = max(self.judged_until, self._judged)
        self.generation = self.log.generation
        self.parameters = self.log.parameters
        setup, _, carried, given = replay_setup(
            self.log.log_stub(), self.setup, self.use_log_parameters, self.controller_override, self.schedule
        )
        self.inputs = LiveInputs(setup, given, carried, self.log.names, self.path, self.resample)
        check_rules(self.rules, self.log.names, self.inputs.measured is not None, self.path)
        self.kernels = []
        self.windows = LiveWindows(self.window)
        self.states = {}
        self._judged = -np.inf

    def advance(self, final: bool = False) -> list[Alarm]:
        """Step the observer over what landed; the alarms that fired."""
        if self.log.resolved is None:
            return []
        if self.inputs is None or self.log.generation != self.generation or self.log.parameters != self.parameters:
            if self.inputs is not None:
                self.log.rewind()
            self._start()
        assert self.inputs is not None
        while True:
            piece = self.log.advance()
            if piece is None:
                break
            try:
                self.inputs.push(*piece)
            except Resample:
                self.resample = True
                self.log.rewind()
                self._start()
        if self.log.generation != self.generation:  # started over while handing out
            return self.advance(final)
        if final and not self.inputs.finished:
            self.inputs.finish()
        if not self.kernels and self.inputs.schedule_known:
            controller = self.inputs.setup.controller
            self.kernels = [LiveKernel(self._controller(controller, law)) for law in self.laws]
        if not self.kernels:
            return []
        for kernel in self.kernels:
            kernel.run(self.inputs)
        return self._judge(final)

    def _judge(self, final: bool) -> list[Alarm]:
        """Each window that became final, judged by the rules for each law."""
        assert self.inputs is not None and self.kernels
        n = self.kernels[0].done
        time = self.inputs.time.values[:n]
        measured = self.inputs.measured.values[:n] if self.inputs.measured is not None else None
        columns = {k: v.values for k, v in self.inputs.columns.items()}
        fired = []
        for a, b, mode in self.windows.advance(time, self.inputs.modes.values[:n], final):
            t_ns = int(self.inputs.time_ns.values[b - 1])
            for kernel in self.kernels:
                controller = kernel.controller
                uppers = (np.inf,) * 3 if controller.law == "paper" else controller.upper_bounds
                bounds = {name: (controller.lower_bounds[i], uppers[i]) for i, name in enumerate(ESTIMATES)}
                stats = window_statistics(time, kernel.out.values, measured, a, b, mode)
                states = self.states.setdefault(controller.law, {})
                alarms = evaluate(self.rules, states, stats, columns, a, b, bounds, self.path, t_ns, controller.law)
                self._judged = stats["stop"]
                if stats["stop"] > self.judged_until:
                    fired += alarms
        self.alarms += fired
        return fired

    def status(self) -> LiveStatus:
        """Where the monitor stands (the estimates of the first law)."""
        status = LiveStatus(alarms=len(self.alarms))
        first, last = self.log.first_ns(), self.log.recorded_ns()
        if first is not None and last is not None:
            status.recorded = (last - first) * 1e-9
        kernel = self.kernels[0] if self.kernels else None
        if kernel is not None and kernel.done and self.inputs is not None:
            k = kernel.done - 1
            status.processed = float(self.inputs.time.values[k])
            row = kernel.out.values[k]
            status.estimates = {name: float(row[OUTPUTS.index(name)]) for name in ESTIMATES}
            status.mode = int(self.inputs.modes.values[k])
            if status.recorded is not None:
                status.lag = max(status.recorded - status.processed, 0.0)
        return status

    def finish(self) -> tuple[dict[str, ReplayResult], bool, list]:
        """The replay result of each law over the whole recording (law -> result, as
        ``replay_logs`` keys them), whether the observer's live outputs were them (else the
        kernel ran again over the finished inputs), and the log's notices."""
        if self.inputs is None or not self.inputs.finished:
            self.advance(final=True)
        log = self.log.final_log()
        try:
            inputs = prepare_inputs(log, self.setup, self.use_log_parameters, self.controller_override, self.schedule)
        except LogError as err:
            err.notices = log.notices
            raise
        controllers = [self._controller(inputs.setup.controller, law) for law in self.laws]
        same = len(self.kernels) == len(controllers) and all(
            self._same(inputs, kernel, controller)
            for kernel, controller in zip(self.kernels, controllers, strict=False)
        )
        results: dict[str, ReplayResult] = {}
        for index, law in enumerate(self.laws):
            if same:
                result = replay_result(inputs, controllers[index], self.kernels[index].out.values, self.window)
            else:
                result = replay_inputs(inputs, law, self.window, **self.law_options)
            results[result.law] = result
        return results, same, list(log.notices)

    def _same(self, inputs: ReplayInputs, kernel: LiveKernel, controller: Controller) -> bool:
        """``kernel`` was stepped over exactly ``inputs`` with ``controller``."""
        live = self.inputs
        assert live is not None
        n = inputs.time.size
        if kernel.done != n or live.ready != n or tuple(kernel.ctrl) != tuple(controller_vector(controller)):
            return False
        pairs = [(live.time_ns.values, inputs.time_ns), (live.time.values, inputs.time)]
        pairs.append((live.modes.values, inputs.modes))
        pairs += [(live.columns[name].values[:n], inputs.columns[name]) for name in KERNEL_INPUTS]
        return all(_identical(a, b) for a, b in pairs)


def _identical(a: np.ndarray, b: np.ndarray) -> bool:
    """The same values, bit for bit (NaNs and signed zeros too)."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    if a.shape != b.shape or a.dtype.itemsize != b.dtype.itemsize:
        return False
    bits = f"u{a.dtype.itemsize}"
    return bool(np.array_equal(a.view(bits), b.view(bits)))
