"""lugretool's IIR design and zero-phase filters against scipy.signal (the reference they
replace, imported here only), to the last bit: the same operations in the same order.

Design: Butterworth orders 1-8 at cutoffs across the band (sections and polynomials),
Chebyshev type I of MATLAB's ``decimate`` (order 8, 0.05 dB, edge 0.8/r for r = 2..50) and a
few other orders and ripples. Filters: ``sosfiltfilt``/``filtfilt`` on random and step signals
of several lengths with the padding of every call site (zero_phase_lowpass: 3 (2N+1) 4 capped
at n - 1; butterworth_filtfilt: 3 N; matlab_decimate: 24; stretches.lowpass: scipy's default),
and the one-pass filters with their steady states. Plus properties derived by hand: unit DC
gain, the steady state under a constant, zero phase on a sine.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from scipy import signal

from lugretool.filters.iir import filtfilt, lfilter, lfilter_zi, sosfilt, sosfilt_zi, sosfiltfilt
from lugretool.filters.iir_design import (
    butterworth_polynomials,
    butterworth_sections,
    chebyshev1_prototype,
    chebyshev1_sections,
    digital_lowpass_zpk,
    zpk_to_polynomials,
)

ORDERS = range(1, 9)
#: fractions of the Nyquist frequency: low (slip detector, 10 Hz at 1 kHz), the 0.45 cap of
#: zero_phase_lowpass, and past 0.5 (where the odd order's real pole turns negative)
EDGES = (0.002, 0.02, 0.1, 0.3, 0.45, 0.6, 0.9)
LENGTHS = (30, 257, 2000)


def _signals(n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(n)
    step = np.where(np.arange(n) < n // 3, -0.2, 1.7)
    return [rng.standard_normal(n), step, 0.05 + 1e-3 * np.cumsum(rng.standard_normal(n))]


@pytest.mark.parametrize("order", ORDERS)
def test_butterworth_design_equals_scipy(order):
    for edge in EDGES:
        assert_array_equal(butterworth_sections(order, edge), signal.butter(order, edge, output="sos"))
        b, a = butterworth_polynomials(order, edge)
        b_ref, a_ref = signal.butter(order, edge)
        assert_array_equal(b, b_ref)
        assert_array_equal(a, a_ref)
        assert b.dtype == a.dtype == np.float64


def test_chebyshev1_of_matlab_decimate_equals_scipy():
    for r in range(2, 51):
        assert_array_equal(chebyshev1_sections(8, 0.05, 0.8 / r), signal.cheby1(8, 0.05, 0.8 / r, output="sos"))
    for order in (1, 3, 4, 5):
        for ripple in (0.05, 1.0, 3.0):
            zpk = digital_lowpass_zpk(chebyshev1_prototype(order, ripple), 0.25)
            b, a = zpk_to_polynomials(*zpk)
            b_ref, a_ref = signal.cheby1(order, ripple, 0.25)
            assert_array_equal(b, b_ref)
            assert_array_equal(a, a_ref)
            assert_array_equal(
                chebyshev1_sections(order, ripple, 0.25), signal.cheby1(order, ripple, 0.25, output="sos")
            )


def test_designs_have_the_gains_of_their_definitions():
    """By hand: a Butterworth low-pass passes DC with gain 1 and the edge at 1/sqrt(2); an
    even-order Chebyshev I has DC gain 10^(-ripple/20) and -ripple dB at its edge."""

    def gain(sections, w):
        z = np.exp(1j * np.pi * w)
        return abs(np.prod([(s[0] * z * z + s[1] * z + s[2]) / (z * z + s[4] * z + s[5]) for s in sections]))

    for order in ORDERS:
        sos = butterworth_sections(order, 0.2)
        assert gain(sos, 0.0) == pytest.approx(1.0, abs=1e-12)
        assert gain(sos, 0.2) == pytest.approx(2**-0.5, abs=1e-12)
    cheb = chebyshev1_sections(8, 0.05, 0.1)
    assert gain(cheb, 0.0) == pytest.approx(10 ** (-0.05 / 20), abs=1e-12)
    assert gain(cheb, 0.1) == pytest.approx(10 ** (-0.05 / 20), abs=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_sosfiltfilt_equals_scipy(order):
    for edge in (0.02, 0.45, 0.6):
        sos = signal.butter(order, edge, output="sos")
        for n in LENGTHS:
            for x in _signals(n):
                for padlen in (None, min(3 * (2 * order + 1) * 4, n - 1), 0):
                    assert_array_equal(sosfiltfilt(sos, x, padlen=padlen), signal.sosfiltfilt(sos, x, padlen=padlen))


def test_sosfiltfilt_of_matlab_decimate_equals_scipy():
    for r in (2, 5, 10, 37):
        sos = signal.cheby1(8, 0.05, 0.8 / r, output="sos")
        for n in LENGTHS:
            for x in _signals(n):
                assert_array_equal(sosfiltfilt(sos, x, padlen=24), signal.sosfiltfilt(sos, x, padlen=24))


@pytest.mark.parametrize("order", ORDERS)
def test_filtfilt_equals_scipy(order):
    for edge in (0.02, 0.3, 0.9):
        b, a = signal.butter(order, edge)
        for n in LENGTHS:
            for x in _signals(n):
                for padlen in (None, 3 * order):
                    if n <= (3 * (order + 1) if padlen is None else padlen):
                        continue
                    assert_array_equal(filtfilt(b, a, x, padlen=padlen), signal.filtfilt(b, a, x, padlen=padlen))


def test_one_pass_filters_and_their_steady_states_equal_scipy():
    x = _signals(500)[0]
    sos = signal.butter(5, 0.1, output="sos")
    assert_array_equal(sosfilt_zi(sos), signal.sosfilt_zi(sos))
    zi = sosfilt_zi(sos) * 0.7
    for got, want in zip(sosfilt(sos, x, zi), signal.sosfilt(sos, x, zi=zi), strict=True):
        assert_array_equal(got, want)
    assert_array_equal(sosfilt(sos, x)[0], signal.sosfilt(sos, x))
    b, a = signal.butter(4, 0.05)
    a_scaled, b_scaled = 3.0 * a, 3.0 * b  # a[0] != 1: both divided by it first
    assert_array_equal(lfilter_zi(b_scaled, a_scaled), signal.lfilter_zi(b_scaled, a_scaled))
    zi = lfilter_zi(b, a) * -1.3
    for got, want in zip(lfilter(b_scaled, a_scaled, x, zi), signal.lfilter(b_scaled, a_scaled, x, zi=zi), strict=True):
        assert_array_equal(got, want)
    b3 = np.array([0.2, 0.3])  # numerator shorter than the denominator: padded with zeros
    assert_array_equal(lfilter(b3, a, x)[0], signal.lfilter(b3, a, x))


def test_steady_state_and_zero_phase_by_hand():
    """A constant stays itself from the first sample (the steady state scaled by it); a sine
    well inside the pass band comes out with gain |H|^2 and no shift."""
    sos = butterworth_sections(4, 0.1)
    y, _ = sosfilt(sos, np.full(50, 2.5), sosfilt_zi(sos) * 2.5)
    np.testing.assert_allclose(y, 2.5, rtol=1e-13)
    t = np.arange(4000)
    x = np.sin(2 * np.pi * 0.002 * t)  # 0.004 of Nyquist, edge 0.1: |H|^2 = 1 / (1 + 0.04^8)
    y = sosfiltfilt(sos, x)
    np.testing.assert_allclose(y[500:-500], x[500:-500], atol=1e-9)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="edge"):
        butterworth_sections(2, 1.0)
    with pytest.raises(ValueError, match="order"):
        butterworth_sections(0, 0.1)
    with pytest.raises(ValueError, match="padlen"):
        sosfiltfilt(butterworth_sections(2, 0.1), np.ones(12), padlen=12)
    with pytest.raises(ValueError, match="shape"):
        sosfilt(np.ones((2, 5)), np.ones(12))


def test_the_call_sites_give_what_their_scipy_recipes_gave():
    """Each filter of identification against the scipy.signal calls it replaced, on one noisy
    ramp-and-hold position of 1 kHz (the shipped logs' rate)."""
    from lugretool.filters.zero_phase import butterworth_filtfilt, matlab_decimate, zero_phase_lowpass
    from lugretool.identify.stretches import lowpass

    rng = np.random.default_rng(27)
    t = np.arange(3001) * 1e-3
    x = np.minimum(t, 1.2) * 0.1 + 1e-5 * rng.standard_normal(t.size)
    for order, cutoff in ((2, 5.0), (2, 300.0), (3, 20.0)):
        wn = min(cutoff / 500.0, 0.45)
        padlen = 3 * (2 * order + 1) * 4
        want = signal.sosfiltfilt(signal.butter(order, wn, output="sos"), x, padlen=padlen)
        assert_array_equal(zero_phase_lowpass(x, cutoff, 1000.0, order), want)
    b, a = signal.butter(4, 30.0 / 500.0)
    assert_array_equal(butterworth_filtfilt(x, 30.0, 1000.0, 4), signal.filtfilt(b, a, x, padlen=12))
    for r in (3, 10, 25):
        want = signal.sosfiltfilt(signal.cheby1(8, 0.05, 0.8 / r, output="sos"), x, padlen=24)
        first = r - (r * -(-x.size // r) - x.size) - 1
        assert_array_equal(matlab_decimate(x, r), want[first::r])
    b, a = signal.butter(2, 10.0 / 500.0)
    assert_array_equal(lowpass(x, 10.0, 1e-3), signal.filtfilt(b, a, x))
