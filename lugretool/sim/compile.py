"""The simulator's first compile, spread over two processes.

With a cold numba cache the first :func:`lugretool.sim.run.simulate` compiles the closed loop,
and numba compiles one function at a time (a global lock). Its two largest parts are
independent: the plant's step (:func:`lugretool.sim.plant.plant_step`) and the cascade
controller (:func:`lugretool.control.controller_step`), about 4 s and 2.5 s of a 10 s compile.
So while this process compiles the plant's step (and a few small functions of the closed
loop), a second Python process compiles the controllers (the cascade's, the velocity and
pressure loops') and the differentiator into the shared cache; the closed loop then loads
them from the cache instead of compiling them.

Only when it can pay: the closed loop and the controller need compiling, numba's cache is on
(the second process hands its result over through it) and this process may use two cores.
Whatever goes wrong in the second process (it is killed after :data:`TIMEOUT_SECONDS`), the
closed loop compiles the controller itself, as it would without it: the results are the same.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

#: the second process is given this long [s]; a compile that long is not worth waiting for
TIMEOUT_SECONDS = 120.0

_PACKAGE_PARENT = str(Path(__file__).resolve().parents[2])
_CONTROLLER_CODE = (
    "import sys; sys.path.insert(0, {parent!r}); from lugretool.sim.compile import compile_controller;"
    " compile_controller()"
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


def compile_controller() -> None:
    """Compile the controllers of the closed loop for its argument types (into numba's cache):
    :func:`lugretool.control.controller_step`, the identification loops' commands and the
    sensors' small functions. The second process's work."""
    from lugretool.control import controller_step, initial_observer_state
    from lugretool.filters import STATE_SIZE, differentiate_step
    from lugretool.sim.kernel import velocity_loop_command
    from lugretool.sim.pressure_loop import pressure_loop_command

    setup, (plant, ctrl, (max_flow, pressure_cubics, command_cubics), filt) = _sample_inputs()
    state = initial_observer_state(setup.controller)
    mode = np.int64(0)
    controller_step(state, plant, ctrl, max_flow, pressure_cubics, command_cubics, mode, *([0.0] * 9))
    gains = np.zeros(2)
    velocity_loop_command(plant, ctrl, max_flow, pressure_cubics, command_cubics, gains, *([0.0] * 7))
    pressure_loop_command(plant, ctrl, max_flow, pressure_cubics, command_cubics, *([0.0] * 6))
    # the differentiator too: the closed loop needs the sensors' functions only once both
    # shares are done, and it balances them
    differentiate_step(np.zeros(STATE_SIZE), filt, 0.0)


def compile_plant_step() -> None:
    """Compile :func:`lugretool.sim.plant.plant_step`, the sensors' finiteness check and
    quantizer and the recorded true friction for the closed loop's argument types: this
    process's share."""
    from lugretool.sim.inputs import initial_plant_state
    from lugretool.sim.kernel import _finite_state, _quantize, _true_friction
    from lugretool.sim.plant import plant_step

    setup, (plant, _, (max_flow, pressure_cubics, command_cubics), _) = _sample_inputs()
    state = initial_plant_state(setup, 0.5)
    factors = (1.0, 1.0, 0.0)  # unused by the instant valve
    plant_step(state, plant, max_flow, pressure_cubics, command_cubics, 0.0, False, 1e-4, factors, factors)
    _finite_state(state, plant)
    _quantize(0.0, 0.0)
    _true_friction(plant, 0.0, 0.0)


def worth_splitting() -> bool:
    """Whether :func:`compile_closed_loop` would run the controller's compile in a second
    process (see the module docstring)."""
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


def compile_closed_loop() -> bool:
    """Before a cold closed loop's first call: compile the controller in a second process while
    this one compiles the plant's step. Returns whether it did (else it does nothing)."""
    if not worth_splitting():
        return False
    second = subprocess.Popen(
        [sys.executable, "-c", _CONTROLLER_CODE.format(parent=_PACKAGE_PARENT)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        compile_plant_step()
    finally:
        try:
            second.wait(timeout=TIMEOUT_SECONDS)
        except subprocess.TimeoutExpired:
            second.kill()
            second.wait()
    return True
