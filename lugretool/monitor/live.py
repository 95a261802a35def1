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

from dataclasses import dataclass, field

import numpy as np

from lugretool.control import controller_vector, initial_observer_state
from lugretool.errors import LogError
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

    def __init__(self, controller: Controller):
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
    """One law over a recording in progress: :meth:`add` message blocks as they land,
    :meth:`advance` to step the observer, :meth:`finish` at the end for the replay result."""

    def __init__(
        self,
        path: str,
        setup: Setup,
        *,
        mapping=None,
        controller_override: Controller | None = None,
        schedule: tuple[float | None, float | None] | None = None,
        use_log_parameters: bool = True,
        law: str | None = None,
        law_options: dict | None = None,
        window: float = 15.0,
        rules: list[Rule] | None = None,
    ):
        self.path = path
        self.setup = setup
        self.controller_override = controller_override
        self.schedule = schedule
        self.use_log_parameters = use_log_parameters
        self.law = law
        self.law_options = dict(law_options or {})
        self.window = window
        self.rules = list(rules or [])
        self.log = LiveLog(path, mapping)
        self.inputs: LiveInputs | None = None
        self.kernel: LiveKernel | None = None
        self.windows = LiveWindows(window)
        self.states: dict[str, RuleState] = {}
        self.alarms: list[Alarm] = []
        #: windows up to this end [s] were judged before the last start-over: not again
        self.judged_until = -np.inf
        self._judged = -np.inf
        self.generation = -1
        self.parameters: dict | None = None
        self.resample = False
        #: the recording was started over at least once (a decision changed on the way)
        self.restarts = 0

    def add(self, scan, blocks, metadata) -> None:
        self.log.add(scan, blocks, metadata)

    def _controller(self, controller: Controller) -> Controller:
        if self.law is not None or self.law_options:
            return controller_for_law(controller, self.law or controller.law, **self.law_options)
        return controller

    def _start(self) -> None:
        """(Re)start the inputs, the kernel and the windows from the first aligned sample."""
        if self.inputs is not None:
            self.restarts += 1
            self.judged_until = max(self.judged_until, self._judged)
        self.generation = self.log.generation
        self.parameters = self.log.parameters
        setup, _, carried, given = replay_setup(
            self.log.log_stub(), self.setup, self.use_log_parameters, self.controller_override, self.schedule
        )
        self.inputs = LiveInputs(setup, given, carried, self.log.names, self.path, self.resample)
        check_rules(self.rules, self.log.names, self.inputs.measured is not None, self.path)
        self.kernel = None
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
        if self.kernel is None and self.inputs.schedule_known:
            self.kernel = LiveKernel(self._controller(self.inputs.setup.controller))
        if self.kernel is None:
            return []
        self.kernel.run(self.inputs)
        return self._judge(final)

    def _judge(self, final: bool) -> list[Alarm]:
        assert self.inputs is not None and self.kernel is not None
        n = self.kernel.done
        time = self.inputs.time.values[:n]
        out = self.kernel.out.values
        measured = self.inputs.measured.values[:n] if self.inputs.measured is not None else None
        columns = {k: v.values for k, v in self.inputs.columns.items()}
        fired = []
        controller = self.kernel.controller
        uppers = (np.inf,) * 3 if controller.law == "paper" else controller.upper_bounds
        bounds = {name: (controller.lower_bounds[i], uppers[i]) for i, name in enumerate(ESTIMATES)}
        for a, b, mode in self.windows.advance(time, self.inputs.modes.values[:n], final):
            stats = window_statistics(time, out, measured, a, b, mode)
            t_ns = int(self.inputs.time_ns.values[b - 1])
            alarms = evaluate(self.rules, self.states, stats, columns, a, b, bounds, self.path, t_ns)
            self._judged = stats["stop"]
            if stats["stop"] > self.judged_until:
                fired += alarms
        self.alarms += fired
        return fired

    def status(self) -> LiveStatus:
        status = LiveStatus(alarms=len(self.alarms))
        first, last = self.log.first_ns(), self.log.recorded_ns()
        if first is not None and last is not None:
            status.recorded = (last - first) * 1e-9
        if self.kernel is not None and self.kernel.done and self.inputs is not None:
            k = self.kernel.done - 1
            status.processed = float(self.inputs.time.values[k])
            row = self.kernel.out.values[k]
            status.estimates = {name: float(row[OUTPUTS.index(name)]) for name in ESTIMATES}
            status.mode = int(self.inputs.modes.values[k])
            if status.recorded is not None:
                status.lag = max(status.recorded - status.processed, 0.0)
        return status

    def finish(self) -> tuple[ReplayResult, bool, list]:
        """The replay result of the whole recording, whether the observer's live outputs
        were it (else the kernel ran again over the finished inputs), and the log's notices."""
        if self.inputs is None or not self.inputs.finished:
            self.advance(final=True)
        log = self.log.final_log()
        try:
            inputs = prepare_inputs(log, self.setup, self.use_log_parameters, self.controller_override, self.schedule)
        except LogError as err:
            err.notices = log.notices
            raise
        controller = self._controller(inputs.setup.controller)
        if self.kernel is not None and self._same(inputs, controller):
            out = self.kernel.out.values
            return replay_result(inputs, controller, out, self.window), True, list(log.notices)
        law_options = self.law_options
        return replay_inputs(inputs, self.law, self.window, **law_options), False, list(log.notices)

    def _same(self, inputs: ReplayInputs, controller: Controller) -> bool:
        """The kernel was stepped over exactly ``inputs`` with ``controller``."""
        live, kernel = self.inputs, self.kernel
        assert live is not None and kernel is not None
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
