"""Inverse model: the force the plant needs for the measured motion, eq. (1) solved for A(p1-p2).

    F_hat = M a + f(v)

with ``a`` and ``v`` differentiated from the measured position and ``f`` the plant's friction:
either the static map (the steady sliding force of both LuGre versions) or the plant's LuGre
model (original or continuous) driven by the measured velocity, whose bristle deflection ``z``
is integrated by RK4 with the velocity linear between samples (``substeps`` steps per sample
interval, as the simulator integrates the plant). The prediction is compared with the measured
force: a force channel, or A (p1 - p2).

:func:`lugre_friction_kernel` and :func:`static_friction_kernel` are the dumb loops;
:func:`predict_force` is the wrapper.
"""

from __future__ import annotations

import numpy as np

from lugretool._jit import jit
from lugretool.errors import LogError, UsageError
from lugretool.model.lugre import MODEL_CODES, lugre_force, static_friction_map, z_rate
from lugretool.params import Plant
from lugretool.params.records import DEFAULT_SUBSTEPS
from lugretool.sim.rk4 import rk4_update

FRICTION_KINDS = ("lugre", "static")


@jit
def static_friction_kernel(velocity, coulomb, static, stribeck_velocity, sigma2, out):
    """``out[k]`` = the static friction map at ``velocity[k]``. [N]"""
    for k in range(velocity.shape[0]):
        out[k] = static_friction_map(velocity[k], coulomb, static, stribeck_velocity, sigma2)


@jit
def lugre_friction_kernel(
    model, time, velocity, sigma0, sigma1, sigma2, coulomb, static, stribeck_velocity, kv, substeps, z_out, out
):
    """LuGre friction along a measured velocity; ``z_out[0]`` holds the initial deflection [m].

    Writes the deflection ``z_out`` [m] and the friction force ``out`` [N] at each sample,
    f = sigma0 z + sigma1 zd + sigma2 v (9), with zd from (7) or (10) for ``model`` 0 or 1.
    """
    z = z_out[0]
    n = time.shape[0]
    for k in range(n):
        rate = z_rate(model, velocity[k], z, sigma0, coulomb, static, stribeck_velocity, kv)
        out[k] = lugre_force(z, rate, velocity[k], sigma0, sigma1, sigma2)
        z_out[k] = z
        if k == n - 1:
            break
        dt = time[k + 1] - time[k]
        h = dt / substeps
        slope = (velocity[k + 1] - velocity[k]) / dt
        for j in range(substeps):
            v0 = velocity[k] + slope * (j * h)
            vm = v0 + 0.5 * h * slope
            v1 = v0 + h * slope
            r1 = z_rate(model, v0, z, sigma0, coulomb, static, stribeck_velocity, kv)
            r2 = z_rate(model, vm, z + 0.5 * h * r1, sigma0, coulomb, static, stribeck_velocity, kv)
            r3 = z_rate(model, vm, z + 0.5 * h * r2, sigma0, coulomb, static, stribeck_velocity, kv)
            r4 = z_rate(model, v1, z + h * r3, sigma0, coulomb, static, stribeck_velocity, kv)
            z = rk4_update(z, h, r1, r2, r3, r4)


def friction_along(
    plant: Plant, time: np.ndarray, velocity: np.ndarray, kind: str = "lugre", substeps: int = DEFAULT_SUBSTEPS
) -> np.ndarray:
    """The plant's friction force along a measured velocity. [N]

    Parameters
    ----------
    plant : Plant
        Its ``friction`` record is used.
    time : array (n,)
        Sample times, strictly increasing. [s]
    velocity : array (n,)
        Piston velocity. [m/s]
    kind : str
        ``lugre``: the plant's dynamic model from z = 0; ``static``: the static map.
    substeps : int
        RK4 steps of z per sample interval (``lugre`` only).
    """
    if kind not in FRICTION_KINDS:
        raise UsageError(f"unknown friction model {kind!r} for the inverse model; expected lugre or static")
    t = np.ascontiguousarray(time, dtype=np.float64)
    v = np.ascontiguousarray(velocity, dtype=np.float64)
    f = plant.friction
    out = np.empty_like(v)
    if kind == "static":
        static_friction_kernel(v, f.coulomb_friction, f.static_friction, f.stribeck_velocity, f.sigma2, out)
        return out
    z = np.zeros_like(v)
    lugre_friction_kernel(
        MODEL_CODES[f.model],
        t,
        v,
        f.sigma0,
        f.sigma1,
        f.sigma2,
        f.coulomb_friction,
        f.static_friction,
        f.stribeck_velocity,
        f.kv,
        int(substeps),
        z,
        out,
    )
    return out


def predict_force(
    plant: Plant,
    time: np.ndarray,
    velocity: np.ndarray,
    acceleration: np.ndarray,
    kind: str = "lugre",
    substeps: int = DEFAULT_SUBSTEPS,
    source: str = "",
) -> np.ndarray:
    """Force the plant needs for a measured motion, M a + f(v), eq. (1). [N]

    Parameters
    ----------
    velocity, acceleration : arrays (n,)
        Measured (differentiated) motion. [m/s], [m/s^2]
    kind, substeps
        See :func:`friction_along`.
    """
    v = np.asarray(velocity, dtype=float)
    a = np.asarray(acceleration, dtype=float)
    for name, values in (("velocity", v), ("acceleration", a)):
        if not np.all(np.isfinite(values)):
            row = int(np.flatnonzero(~np.isfinite(values))[0])
            raise LogError(f"{source}: {name} is not finite at row {row}")
    return plant.cylinder.moving_mass * a + friction_along(plant, time, v, kind, substeps)


def measured_force(columns: dict[str, np.ndarray], plant: Plant) -> tuple[np.ndarray, str]:
    """The measured force on the piston: the ``force`` channel, else A (p1 - p2). [N]

    Returns the force and a description of where it came from.
    """
    if "force" in columns:
        return np.asarray(columns["force"], dtype=float), "the force channel"
    area = plant.cylinder.area
    return area * (np.asarray(columns["pressure_1"]) - np.asarray(columns["pressure_2"])), "A (p1 - p2)"
