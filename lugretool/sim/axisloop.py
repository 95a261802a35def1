"""The closed loop of a force-driven axis: a linear position controller
(:class:`~lugretool.params.axis.PositionController`) on a mass with static friction
(:func:`lugretool.model.axis.axis_acceleration`).

At each control period k the law reads the position q(t_k) (its FIR filter and backward
difference, :func:`lugretool.control.position_pd_command`), and the command computed at k is
applied, held, over [t_(k+d), t_(k+d+1)) for a loop delay of d periods (0 V before). The drive
force is ``output_gain`` times the applied command, plus an external force when one is given
(held over each period). The plant is integrated by classical RK4 with ``substeps`` steps per
period and sign(v) (no smoothing): first order at the velocity reversals, where RK4 steps
through the discontinuity, so use >= 4 (the default 10 matches ode45 with MaxStep T/10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lugretool._jit import jit
from lugretool.control import position_pd_command
from lugretool.errors import UsageError
from lugretool.model.axis import axis_acceleration
from lugretool.params.axis import ForcePlant, PositionController
from lugretool.sim.rk4 import rk4_update

#: RK4 steps per control period of the force-driven loop
DEFAULT_AXIS_SUBSTEPS = 10


@jit
def axis_loop_kernel(
    reference,
    external,
    period,
    substeps,
    plant,
    taps,
    gains,
    delay,
    position0,
    out_position,
    out_velocity,
    out_command,
    out_acceleration,
):
    """Run the loop over ``reference.shape[0]`` periods, writing the outputs at each t_k.

    ``plant`` = (M [kg], offset [N], Fc+, Fs+ [N], Fv+ [N s/m], Fc-, Fs- [N], Fv- [N s/m],
    vs [m/s]); ``gains`` = (kp [1/s], kv [V/(m/s)], output gain [N/V], limit [V]); ``taps`` the
    FIR on the position, newest first. Outputs: position [m] and velocity [m/s] at t_k, the
    command applied over [t_k, t_k+1) [V], the acceleration just after t_k [m/s^2].
    """
    n = reference.shape[0]
    m, off = plant[0], plant[1]
    fcp, fsp, fvp, fcn, fsn, fvn, vs = plant[2], plant[3], plant[4], plant[5], plant[6], plant[7], plant[8]
    kp, kv, gain, limit = gains[0], gains[1], gains[2], gains[3]
    ntaps = taps.shape[0]
    history = np.full(ntaps, position0)  # measured positions, newest first
    filtered_previous = position0
    pending = np.zeros(delay + 1)  # commands waiting to be applied, oldest first
    x, v = position0, 0.0
    h = period / substeps
    for k in range(n):
        for i in range(ntaps - 1, 0, -1):
            history[i] = history[i - 1]
        history[0] = x
        filtered = 0.0
        for i in range(ntaps):
            filtered += taps[i] * history[i]
        command = position_pd_command(reference[k], x, filtered, filtered_previous, period, kp, kv, limit)
        filtered_previous = filtered
        pending[delay] = command
        applied = pending[0]
        for i in range(delay):
            pending[i] = pending[i + 1]
        force = gain * applied + external[k]
        out_position[k] = x
        out_velocity[k] = v
        out_command[k] = applied
        out_acceleration[k] = axis_acceleration(v, force, m, off, fcp, fsp, fvp, fcn, fsn, fvn, vs)
        for _ in range(substeps):
            a1 = axis_acceleration(v, force, m, off, fcp, fsp, fvp, fcn, fsn, fvn, vs)
            a2 = axis_acceleration(v + 0.5 * h * a1, force, m, off, fcp, fsp, fvp, fcn, fsn, fvn, vs)
            a3 = axis_acceleration(v + 0.5 * h * a2, force, m, off, fcp, fsp, fvp, fcn, fsn, fvn, vs)
            a4 = axis_acceleration(v + h * a3, force, m, off, fcp, fsp, fvp, fcn, fsn, fvn, vs)
            x = rk4_update(x, h, v, v + 0.5 * h * a1, v + 0.5 * h * a2, v + h * a3)
            v = rk4_update(v, h, a1, a2, a3, a4)


def plant_vector(plant: ForcePlant) -> np.ndarray:
    """The kernel's plant tuple of ``plant`` (see :func:`axis_loop_kernel`)."""
    f = plant.friction
    # without a Stribeck peak vs has no effect: any finite value (NaN would poison 0 x exp(...))
    vs = f.stribeck_velocity if f.has_peak else 1.0
    return np.array([plant.mechanics.moving_mass, plant.mechanics.force_offset, *f.positive, *f.negative, vs])


@dataclass(frozen=True)
class AxisLoopResult:
    """Signals of a simulated force-driven loop at the control instants t_k = k T."""

    time: np.ndarray  #: [s]
    position_ref: np.ndarray  #: [m]
    position: np.ndarray  #: [m]
    velocity: np.ndarray  #: [m/s]
    command: np.ndarray  #: the applied command [V]
    force: np.ndarray  #: the drive force, output gain x applied command [N]
    acceleration: np.ndarray  #: [m/s^2]


def simulate_axis_loop(
    plant: ForcePlant,
    controller: PositionController,
    reference: np.ndarray,
    *,
    external_force: np.ndarray | None = None,
    substeps: int = DEFAULT_AXIS_SUBSTEPS,
    start: float = 0.0,
) -> AxisLoopResult:
    """Simulate the loop on ``reference`` (one value per control period), from rest at ``start``.

    Parameters
    ----------
    plant : ForcePlant
        The axis.
    controller : PositionController
        The law, its gains, saturation, output gain, period and loop delay.
    reference : array (n,)
        Reference position at each control instant. [m]
    external_force : array (n,), optional
        External force held over each period, added to the drive force. [N]
    substeps : int
        RK4 steps per control period.
    start : float
        Initial position (at rest, the filter's history there). [m]
    """
    ref = np.ascontiguousarray(reference, dtype=np.float64)
    n = ref.size
    if n < 2 or not np.all(np.isfinite(ref)):
        raise UsageError("the reference of the force-driven loop needs >= 2 finite samples")
    if isinstance(substeps, bool) or not (isinstance(substeps, int) and 1 <= substeps <= 10_000):
        raise UsageError(f"substeps {substeps!r} must be an integer in 1..10000")
    ext = np.zeros(n) if external_force is None else np.ascontiguousarray(external_force, dtype=np.float64)
    if ext.shape != (n,) or not np.all(np.isfinite(ext)):
        raise UsageError("the external force must be finite, one value per reference sample")
    c = controller
    gains = np.array([c.position_gain, c.velocity_gain, c.output_gain, c.command_limit])
    taps = np.asarray(c.velocity_filter, dtype=np.float64)
    outs = [np.empty(n) for _ in range(4)]
    axis_loop_kernel(
        ref, ext, c.control_period, substeps, plant_vector(plant), taps, gains, c.loop_delay, float(start), *outs
    )
    position, velocity, command, acceleration = outs
    time = np.arange(n) * c.control_period
    return AxisLoopResult(time, ref, position, velocity, command, c.output_gain * command, acceleration)
