"""Numerical differentiation of measured position: one filter for the simulator and the replay.

Two causal differentiators, both stepped one sample at a time by :func:`differentiate_step`:

- ``backward``: v_k = (y_k - y_{k-1}) / dt, a_k = (v_k - v_{k-1}) / dt;
- ``lowpass``: a second-order state-variable filter
  ``x1' = x2, x2' = wc^2 (y - x1) - 2 zeta wc x2`` discretized exactly for a zero-order-hold
  input; velocity is ``x2`` and acceleration ``x2'`` (both low-pass filtered derivatives with
  cutoff ``wc = 2 pi f_c``). The position is taken as linear between samples (first-order
  hold), for which the discretization is exact; a zero-order hold would bias the acceleration by
  about ``wc^2 v dt / 2``.

The coefficient array built by :func:`differentiator_coefficients` fully defines the filter;
the state array (4 floats) starts at zeros and the first sample initializes it.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from lugretool._jit import jit

BACKWARD, LOWPASS = 0.0, 1.0
#: layout of the coefficient array
_KIND, _A00, _A01, _A10, _A11, _B0, _B1, _C0, _C1, _WC2, _TWO_ZETA_WC, _DT = range(12)
STATE_SIZE = 4


def differentiator_coefficients(
    kind: str, sample_period: float, cutoff_frequency: float = 25.0, damping_ratio: float = 1.0 / math.sqrt(2.0)
) -> np.ndarray:
    """Coefficients of the differentiator ``kind`` (``backward`` or ``lowpass``).

    Parameters
    ----------
    kind : str
        ``backward`` or ``lowpass``.
    sample_period : float
        Time between samples. [s]
    cutoff_frequency : float
        Cutoff of the low-pass differentiator. [Hz]
    damping_ratio : float
        Damping ratio of the low-pass differentiator. [-]

    Returns
    -------
    array (12,)
        A new array each call; the matrix exponential behind it is computed once per set of
        arguments and process (:func:`_coefficients`): a call into BLAS wakes OpenBLAS's
        threads, which then spin on the other cores for a good part of the run that follows
        (0.1 s of CPU time per 300 s simulation).
    """
    return np.array(_coefficients(kind, float(sample_period), float(cutoff_frequency), float(damping_ratio)))


@functools.lru_cache(maxsize=64)
def _coefficients(kind: str, sample_period: float, cutoff_frequency: float, damping_ratio: float) -> tuple:
    coefficients = np.zeros(12)
    coefficients[_DT] = sample_period
    if kind == "backward":
        coefficients[_KIND] = BACKWARD
        return tuple(coefficients.tolist())
    if kind != "lowpass":
        raise ValueError(f"unknown differentiator {kind!r}; expected backward or lowpass")
    wc = 2.0 * math.pi * cutoff_frequency
    a = np.array([[0.0, 1.0], [-wc * wc, -2.0 * damping_ratio * wc]])
    b = np.array([0.0, wc * wc])
    # exact first-order-hold discretization: augment the state with the input u and its
    # slope w (u' = w, w' = 0) and take one matrix exponential
    augmented = np.zeros((4, 4))
    augmented[:2, :2] = a
    augmented[:2, 2] = b
    augmented[2, 3] = 1.0
    from scipy.linalg import expm

    phi = expm(augmented * sample_period)
    coefficients[_KIND] = LOWPASS
    coefficients[_A00 : _A11 + 1] = phi[:2, :2].ravel()
    coefficients[_B0], coefficients[_B1] = phi[0, 2], phi[1, 2]
    # multiplies the slope w = (y_k - y_{k-1}) / dt
    coefficients[_C0], coefficients[_C1] = phi[0, 3], phi[1, 3]
    coefficients[_WC2] = wc * wc
    coefficients[_TWO_ZETA_WC] = 2.0 * damping_ratio * wc
    return tuple(coefficients.tolist())


@jit
def differentiate_step(state, coefficients, position):
    """Advance the differentiator by one sample; return (velocity [m/s], acceleration [m/s^2]).

    ``state`` (4 floats, zeros before the first sample) is updated in place.
    """
    if coefficients[_KIND] == BACKWARD:
        # state: previous position, previous velocity, samples seen
        if state[2] == 0.0:
            state[0] = position
            state[2] = 1.0
            return 0.0, 0.0
        velocity = (position - state[0]) / coefficients[_DT]
        acceleration = 0.0 if state[2] == 1.0 else (velocity - state[1]) / coefficients[_DT]
        state[0] = position
        state[1] = velocity
        state[2] = 2.0
        return velocity, acceleration
    # state: filtered position x1, filtered velocity x2, initialized flag, previous position
    if state[2] == 0.0:
        state[0] = position
        state[1] = 0.0
        state[2] = 1.0
        state[3] = position
        return 0.0, 0.0
    previous = state[3]
    slope = (position - previous) / coefficients[_DT]
    x1 = (
        coefficients[_A00] * state[0]
        + coefficients[_A01] * state[1]
        + coefficients[_B0] * previous
        + coefficients[_C0] * slope
    )
    x2 = (
        coefficients[_A10] * state[0]
        + coefficients[_A11] * state[1]
        + coefficients[_B1] * previous
        + coefficients[_C1] * slope
    )
    state[0] = x1
    state[1] = x2
    state[3] = position
    acceleration = coefficients[_WC2] * (position - x1) - coefficients[_TWO_ZETA_WC] * x2
    return x2, acceleration


@jit
def _differentiate_series(positions, coefficients, state, velocity_out, acceleration_out):
    for k in range(positions.shape[0]):
        velocity_out[k], acceleration_out[k] = differentiate_step(state, coefficients, positions[k])


def differentiate(positions, coefficients, state: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of a uniformly sampled position series, sample by sample,
    exactly as the simulated controller computes them. [m/s], [m/s^2]

    ``state`` (:data:`STATE_SIZE` floats, zeros before the first sample) carries the filter from
    one call to the next and is updated in place: a series given in pieces, each with the state
    the previous piece left, gives the same values, bit for bit, as the whole series at once
    (without ``state`` the series starts from zeros)."""
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    velocity = np.empty_like(positions)
    acceleration = np.empty_like(positions)
    if state is None:
        state = np.zeros(STATE_SIZE)
    coefficients = np.ascontiguousarray(coefficients, dtype=np.float64)
    _differentiate_series(positions, coefficients, state, velocity, acceleration)
    return velocity, acceleration
