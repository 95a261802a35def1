"""The simulator's first compile, spread over two processes.

With a cold numba cache the first :func:`lugretool.sim.run.simulate` compiles the closed loop,
and numba compiles one function at a time (a global lock). Most of it is independent parts:
the plant's step (:func:`lugretool.sim.plant.plant_step`, about 3 s), the cascade controller
(:func:`lugretool.control.controller_step`, about 2.5 s) with the velocity and pressure loops
that reuse its valve inversion, and small functions of the sensors (about 1 s). So a second
process compiles some of them into the shared cache while this one compiles the others, and the
closed loop then loads them from the cache instead of compiling them (numba loads a callee from
its cache when it has an entry there, else compiles it: the same code either way).

The parts are shared out as they go ("work stealing", :func:`_walk`): this process takes them
from the front of :data:`ORDER` (the plant's step first), the second from the back (the
controller first, then the loops that call its parts, which this process takes too once the
controller is done), each claiming a part before compiling it, so that none is compiled twice
and whichever process is ahead takes the parts in between: the outcome is the same whatever the
interleaving, only the time varies. Numba writes
its cache files to a temporary name and renames them, so a file is never read half-written.

The second process is a fork of this one where it can be (Linux, a process of one thread): it
starts compiling at once, with everything imported and numba's compiler set up; else a fresh
Python process, about 0.9 s of imports and set-up before it compiles. Only when it can pay: the
closed loop and the controller need compiling, numba's cache is on (the second process hands its
result over through it) and this process may use two cores. Whatever goes wrong in the second
process (it is killed after :data:`TIMEOUT_SECONDS`), the closed loop compiles what is missing
itself, as it would without it (a part the second process claimed but never wrote included):
the results are the same.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

#: the second process is given this long [s]; a compile that long is not worth waiting for
TIMEOUT_SECONDS = 120.0
#: how often this process looks whether the forked second one has ended, once its own part is done [s]
_POLL = 0.005

#: the closed loop's independent parts, in the order this process takes them (the second one
#: takes them from the end). The velocity and pressure loops come after the controller, whose
#: parts they call: this process takes one only once the controller is in the cache. The first
#: is tiny: before a fork this process compiles it, which sets numba's compiler up (0.6 s of
#: numba's first compile in a process) for both
ORDER = (
    "_quantize",
    "plant_step",
    "_finite_state",
    "_true_friction",
    "differentiate_step",
    "pressure_loop_command",
    "velocity_loop_command",
    "controller_step",
)
#: the parts that call the controller's: this process takes them only once it is compiled
AFTER_CONTROLLER = ("pressure_loop_command", "velocity_loop_command")
#: the part this process leaves to the second one
CONTROLLER = "controller_step"
#: the mark of a part compiled (into the cache), beside its claim
DONE = ".done"

_PACKAGE_PARENT = str(Path(__file__).resolve().parents[2])
#: (a process of its own: it collects cycles as rarely as the command line does, numba's compile
#: allocating millions of short-lived objects, and has no interpreter teardown to wait for)
_SECOND_CODE = (
    "import gc, os, sys; gc.set_threshold(50_000, 10, 10); sys.path.insert(0, {parent!r});"
    " from lugretool.sim.compile import compile_second; compile_second(sys.argv[1], sys.argv[2] == 'spool');"
    " os._exit(0)"
)


def _sample_inputs() -> Any:
    """The kernel's inputs for the preset bench (:func:`lugretool.sim.inputs.kernel_inputs`):
    the types the closed loop calls with. The differentiator's coefficients have the same type
    whatever its kind, and the backward one's need no scipy (0.2 s of the second process's start)."""
    from lugretool.control import controller_vector, plant_vector, valve_arrays
    from lugretool.filters import differentiator_coefficients
    from lugretool.params import preset

    setup = preset("sobczyk2016")
    plant, controller = setup.plant, setup.controller
    filt = differentiator_coefficients("backward", controller.control_period)
    return setup, (plant_vector(plant), controller_vector(controller), valve_arrays(plant.valve), filt)


def compile_parts(spool: bool = False) -> dict[str, Callable[[], object]]:
    """Each part of :data:`ORDER`: a call that compiles it for the closed loop's argument types:
    the plant's step without the spool's path (the instant valve: ``None`` for its propagators),
    or with it (``spool``: a tuple of three floats for each, which type the closed loop passes
    on). The values do not matter, only their types."""
    from lugretool.control import controller_step, initial_observer_state
    from lugretool.filters import STATE_SIZE, differentiate_step
    from lugretool.sim.inputs import initial_plant_state
    from lugretool.sim.kernel import _finite_state, _quantize, _true_friction, velocity_loop_command
    from lugretool.sim.plant import plant_step
    from lugretool.sim.pressure_loop import pressure_loop_command

    setup, (plant, ctrl, (max_flow, fp, fu), filt) = _sample_inputs()
    state = initial_plant_state(setup, 0.5)
    factors = ((1.0, 1.0, 0.0), (1.0, 1.0, 0.0)) if spool else (None, None)
    return {
        "plant_step": lambda: plant_step(state, plant, max_flow, fp, fu, 0.0, False, 1e-4, *factors),
        "_finite_state": lambda: _finite_state(state, plant),
        "_quantize": lambda: _quantize(0.0, 0.0),
        "_true_friction": lambda: _true_friction(plant, 0.0, 0.0),
        "differentiate_step": lambda: differentiate_step(np.zeros(STATE_SIZE), filt, 0.0),
        "pressure_loop_command": lambda: pressure_loop_command(plant, ctrl, max_flow, fp, fu, *([0.0] * 6)),
        "velocity_loop_command": lambda: velocity_loop_command(
            plant, ctrl, max_flow, fp, fu, np.zeros(2), *([0.0] * 7)
        ),
        "controller_step": lambda: controller_step(
            initial_observer_state(setup.controller), plant, ctrl, max_flow, fp, fu, np.int64(0), *([0.0] * 9)
        ),
    }


def _walk(order: tuple[str, ...], claims: str, parts: dict[str, Callable[[], object]]) -> list[str]:
    """Compile the parts named in ``order`` that the other process has not claimed, each after
    claiming it (a directory of its name under ``claims``: made by one process only), and
    marking it done after (the name and :data:`DONE`). Returns the parts compiled here."""
    done = []
    for name in order:
        try:
            os.mkdir(os.path.join(claims, name))
        except FileExistsError:  # the other process has it
            continue
        parts[name]()
        os.mkdir(os.path.join(claims, name + DONE))
        done.append(name)
    return done


def compile_second(claims: str, spool: bool = False) -> None:
    """The second process's share: the parts of :data:`ORDER` from the back that this process
    has not claimed (the controller first), claimed in the directory ``claims``; ``spool``: as
    :func:`compile_parts`."""
    _walk(ORDER[::-1], claims, compile_parts(spool))


def compile_first(claims: str, parts: dict[str, Callable[[], object]], alive: Callable[[], bool]) -> list[str]:
    """This process's share: the parts of :data:`ORDER` from the front (the plant's step first)
    that the second process has not claimed, then, once the second one has compiled the
    controller (while it is ``alive()``), those of :data:`AFTER_CONTROLLER` it has not claimed
    (else their callees would be compiled twice). Returns the parts compiled here."""
    done = _walk(tuple(name for name in ORDER if name not in (*AFTER_CONTROLLER, CONTROLLER)), claims, parts)
    controller = os.path.join(claims, CONTROLLER + DONE)
    while not os.path.isdir(controller) and alive():
        time.sleep(_POLL)
    if os.path.isdir(controller):
        done += _walk(AFTER_CONTROLLER, claims, parts)
    return done


def worth_splitting() -> bool:
    """Whether :func:`compile_closed_loop` would share the compile with a second process (see
    the module docstring)."""
    import numba

    from lugretool import _jit
    from lugretool.control import controller_step
    from lugretool.executor import available_cores
    from lugretool.sim.kernel import closed_loop
    from lugretool.sim.plant import plant_step

    return (
        _jit.CACHE
        and not getattr(numba.config, "DISABLE_JIT", False)  # plain Python: nothing compiles, ever
        and available_cores() >= 2
        and _jit.needs_compile(closed_loop)
        and _jit.needs_compile(controller_step)
        and _jit.needs_compile(plant_step)
    )


def _can_fork() -> bool:
    """Whether the second process can be a fork of this one: on Linux, from a process of one
    thread (a fork keeps only the calling thread, and a lock another one held stays held)."""
    return sys.platform.startswith("linux") and threading.active_count() == 1


def _fork_second(claims: str, spool: bool = False) -> int:
    """Fork the second process (:func:`compile_second`); returns its pid. The child writes
    nothing but numba's cache and leaves with ``os._exit``: nothing of this process's (open
    files, exit handlers, signal handlers: the command line's remove its partial outputs) runs
    in it, and Ctrl-C or SIGTERM end it at once."""
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child (its exit status is the test's)
        code = 1
        try:
            for number in (signal.SIGINT, signal.SIGTERM):
                if signal.getsignal(number) != signal.SIG_IGN:  # (an ignored one stays ignored)
                    signal.signal(number, signal.SIG_DFL)
            quiet = os.open(os.devnull, os.O_RDWR)
            for fd in (0, 1, 2):
                os.dup2(quiet, fd)
            compile_second(claims, spool)
            code = 0
        finally:
            os._exit(code)
    return pid


def _running(pid: int) -> bool:
    """Whether the forked second process ``pid`` runs still (without reaping it)."""
    return os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None


def _wait_forked(pid: int, timeout: float) -> None:
    """Wait for the forked second process ``pid`` to end, killing it after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while os.waitpid(pid, os.WNOHANG) == (0, 0):
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return
        time.sleep(_POLL)


def compile_closed_loop(spool: bool = False) -> bool:
    """Before a cold closed loop's first call: compile its parts in two processes (see the module
    docstring), with the plant's step for the instant valve or, ``spool``, for the spool's
    dynamics (:func:`compile_parts`). Returns whether it did (else it does nothing)."""
    if not worth_splitting():
        return False
    try:
        claims = tempfile.mkdtemp(prefix="lugretool-compile-")
    except OSError:  # no temporary directory: the closed loop compiles it all
        return False
    parts = compile_parts(spool)
    try:
        if _can_fork():
            _walk(ORDER[:1], claims, parts)  # numba's compiler set up, for the fork too
            pid = _fork_second(claims, spool)
            try:
                compile_first(claims, parts, lambda: _running(pid))
            except BaseException:  # (an interrupt: the second process's work is not wanted)
                _wait_forked(pid, 0.0)
                raise
            _wait_forked(pid, TIMEOUT_SECONDS)
        else:
            model = "spool" if spool else "instant"
            second = subprocess.Popen(
                [sys.executable, "-c", _SECOND_CODE.format(parent=_PACKAGE_PARENT), claims, model],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            try:
                compile_first(claims, parts, lambda: second.poll() is None)
            finally:
                try:
                    second.wait(timeout=TIMEOUT_SECONDS)
                except subprocess.TimeoutExpired:
                    second.kill()
                    second.wait()
    finally:
        shutil.rmtree(claims, ignore_errors=True)
    return True
