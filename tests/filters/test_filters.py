"""The differentiators of lugretool.filters: backward differences by hand, the low-pass
state-variable filter against scipy's solve_ivp on the same (piecewise-linear) input, and the
filter's steady-state responses derived by hand from its transfer function."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lugretool.filters import STATE_SIZE, differentiate, differentiate_step, differentiator_coefficients

DT = 1e-3  # [s] the controller's period (docs/model.md section 4)
CUTOFF = 25.0  # [Hz]
ZETA = 1.0 / math.sqrt(2.0)
WC = 2.0 * math.pi * CUTOFF


def test_backward_differences_by_hand():
    """y_k = c (k dt)^2: v_k = (y_k - y_{k-1}) / dt = c dt (2k - 1), a_k = (v_k - v_{k-1}) / dt = 2c;
    the first sample gives (0, 0) and the second an acceleration of 0 (no previous velocity)."""
    c = 3.0
    k = np.arange(50)
    y = c * (k * DT) ** 2
    velocity, acceleration = differentiate(y, differentiator_coefficients("backward", DT))
    assert velocity[0] == 0.0 and acceleration[0] == 0.0 and acceleration[1] == 0.0
    np.testing.assert_allclose(velocity[1:], c * DT * (2 * k[1:] - 1), rtol=1e-9)
    np.testing.assert_allclose(acceleration[2:], 2.0 * c, rtol=1e-6)


def _lowpass_reference(times, positions):
    """x1' = x2, x2' = wc^2 (u - x1) - 2 zeta wc x2 with u linear between samples (the
    first-order hold the filter assumes), from x1 = y_0, x2 = 0; one solve_ivp per interval so
    that the kinks of u fall on interval ends. Returns x2 and x2' at the samples."""
    state = np.array([positions[0], 0.0])
    velocity, acceleration = [0.0], [0.0]
    for i in range(1, times.size):
        t0, t1, u0, u1 = times[i - 1], times[i], positions[i - 1], positions[i]
        slope = (u1 - u0) / (t1 - t0)

        def rhs(t, x, t0=t0, u0=u0, slope=slope):
            u = u0 + slope * (t - t0)
            return [x[1], WC * WC * (u - x[0]) - 2.0 * ZETA * WC * x[1]]

        solution = solve_ivp(rhs, (t0, t1), state, method="DOP853", rtol=1e-13, atol=1e-15)
        assert solution.success
        state = solution.y[:, -1]
        velocity.append(state[1])
        acceleration.append(WC * WC * (u1 - state[0]) - 2.0 * ZETA * WC * state[1])
    return np.array(velocity), np.array(acceleration)


def test_lowpass_discretization_is_exact_for_a_first_order_hold():
    """On any sampled input the filter equals the continuous filter driven by the linear
    interpolation of the samples (docs: exact first-order-hold discretization)."""
    rng = np.random.default_rng(4)
    times = np.arange(120) * DT
    positions = 0.5 + 0.4 * np.sin(2.0 * times) + 2e-5 * rng.standard_normal(times.size)
    velocity, acceleration = differentiate(positions, differentiator_coefficients("lowpass", DT, CUTOFF, ZETA))
    ref_velocity, ref_acceleration = _lowpass_reference(times, positions)
    np.testing.assert_allclose(velocity, ref_velocity, rtol=0, atol=1e-11 * np.abs(ref_velocity).max())
    np.testing.assert_allclose(acceleration, ref_acceleration, rtol=0, atol=1e-11 * np.abs(ref_acceleration).max())


def test_lowpass_steady_state_responses_by_hand():
    """H(s) = wc^2 / (s^2 + 2 zeta wc s + wc^2) acts on y' (velocity) and y'' (acceleration).
    A ramp y = v0 t: v -> v0, a -> 0 (H(0) = 1). A parabola y = c t^2 / 2: v -> c (t - 2 zeta / wc)
    (the lag H'(0) = -2 zeta / wc), a -> c. The transient decays as exp(-zeta wc t): after 1 s,
    exp(-111). The parabola's linear interpolation adds a 1 kHz ripple to y' of amplitude
    c dt / 2, attenuated by |H| ~ (25 / 1000)^2 in v (about 3e-7 c) and giving about
    c dt wc^2 / (2 * 2 pi 1000 Hz) = 2e-3 c in a."""
    coefficients = differentiator_coefficients("lowpass", DT, CUTOFF, ZETA)
    t = np.arange(1001) * DT
    v0, c = 0.25, 1.5
    velocity, acceleration = differentiate(v0 * t, coefficients)
    assert velocity[-1] == pytest.approx(v0, rel=1e-12)
    assert abs(acceleration[-1]) < 1e-10
    velocity, acceleration = differentiate(0.5 * c * t * t, coefficients)
    lag = 2.0 * ZETA / WC  # 9.0 ms
    assert velocity[-1] == pytest.approx(c * (t[-1] - lag), abs=1e-6 * c)
    assert abs(velocity[-1] - c * t[-1]) > 1e3 * 1e-6 * c  # the lag is resolved
    assert acceleration[-1] == pytest.approx(c, abs=4e-3 * c)


@pytest.mark.parametrize("kind", ["backward", "lowpass"])
def test_series_equals_sample_by_sample(kind):
    """differentiate() over a series is the controller's differentiate_step, sample by sample."""
    coefficients = differentiator_coefficients(kind, DT, CUTOFF, ZETA)
    positions = 0.5 + 0.4 * np.sin(2.0 * np.arange(200) * DT)
    state = np.zeros(STATE_SIZE)
    stepped = np.array([differentiate_step(state, coefficients, y) for y in positions])
    velocity, acceleration = differentiate(positions, coefficients)
    np.testing.assert_array_equal(velocity, stepped[:, 0])
    np.testing.assert_array_equal(acceleration, stepped[:, 1])


def test_unknown_differentiator_is_an_error():
    with pytest.raises(ValueError, match="unknown differentiator 'spline'"):
        differentiator_coefficients("spline", DT)
