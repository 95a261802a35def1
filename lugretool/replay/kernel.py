"""The replay kernel: the controller's own observer and adaptation step over a recorded log.

:func:`replay_kernel` calls :func:`lugretool.control.observer_step` and
:func:`lugretool.control.tracking_errors`, the functions the simulated controller calls.
"""

from __future__ import annotations

import dataclasses

from lugretool._jit import jit
from lugretool.control import (
    SIGMA0_HAT,
    SIGMA1_HAT,
    SIGMA2_HAT,
    Z_HAT,
    observer_step,
    tracking_errors,
)
from lugretool.errors import UsageError
from lugretool.params import ADAPTATION_LAWS, Controller

ESTIMATES = ("sigma0_hat", "sigma1_hat", "sigma2_hat")
OUTPUTS = ("sigma0_hat", "sigma1_hat", "sigma2_hat", "z_hat", "friction_hat")
#: column of each output in the replay kernel's ``out``
OUT_SIGMA0_HAT = OUTPUTS.index("sigma0_hat")
OUT_SIGMA1_HAT = OUTPUTS.index("sigma1_hat")
OUT_SIGMA2_HAT = OUTPUTS.index("sigma2_hat")
OUT_Z_HAT = OUTPUTS.index("z_hat")
OUT_FRICTION_HAT = OUTPUTS.index("friction_hat")


@jit
def replay_kernel(
    ctrl, modes, position, velocity, acceleration, position_ref, velocity_ref, acceleration_ref, state, out
):
    """Observer and adaptation over a log; ``out`` (n, 5) gets the estimates used at each
    sample (before that sample's update, as the simulator records them) and friction_hat."""
    for k in range(position.shape[0]):
        _, _, _, sliding, sliding_rate = tracking_errors(
            ctrl, position[k], velocity[k], acceleration[k], position_ref[k], velocity_ref[k], acceleration_ref[k]
        )
        out[k, OUT_SIGMA0_HAT] = state[SIGMA0_HAT]
        out[k, OUT_SIGMA1_HAT] = state[SIGMA1_HAT]
        out[k, OUT_SIGMA2_HAT] = state[SIGMA2_HAT]
        out[k, OUT_Z_HAT] = state[Z_HAT]
        friction_hat, _, _ = observer_step(state, ctrl, modes[k], velocity[k], acceleration[k], sliding, sliding_rate)
        out[k, OUT_FRICTION_HAT] = friction_hat


def controller_for_law(controller: Controller, law: str, **options) -> Controller:
    """``controller`` with adaptation law ``law`` and any of ``leakage_rate``,
    ``deadzone_width``, ``upper_bounds`` changed."""
    if law not in ADAPTATION_LAWS:
        raise UsageError(f"unknown adaptation law {law!r}; expected one of {', '.join(ADAPTATION_LAWS)}")
    changes = {k: v for k, v in options.items() if v is not None}
    return dataclasses.replace(controller, law=law, **changes)


def needs_compile() -> bool:
    """Whether the next replay compiles its kernel first (a cold numba cache)."""
    from lugretool._jit import needs_compile as _needs_compile

    return _needs_compile(replay_kernel)
