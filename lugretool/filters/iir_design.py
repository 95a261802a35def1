"""Digital low-pass IIR design: Butterworth and Chebyshev type I, in sections or polynomials.

The recipe is the textbook one, step for step as :func:`scipy.signal.iirfilter` computes it
(so that the coefficients are the same to the last bit, and the filters of identification do
not change when scipy's import, about a second, is left out):

1. the analog prototype's zeros, poles and gain with its edge at 1 rad/s
   (:func:`butterworth_prototype`, :func:`chebyshev1_prototype`);
2. the edge pre-warped to ``4 tan(pi Wn / 2)`` (sample rate 2, so that the digital edge lands
   on ``Wn`` of the Nyquist frequency) and the prototype scaled to it;
3. the bilinear transform ``s = 4 (z - 1) / (z + 1)``: every zero at infinity lands on
   ``z = -1``;
4. either second-order sections (:func:`zpk_to_sections`: the pole closest to the unit circle
   goes into the last section with its nearest zero, the gain into the first section) or the
   polynomials ``b, a`` of the whole transfer function (:func:`zpk_to_polynomials`).

Everything here is small numpy work on a handful of complex numbers; the per-sample filters
are in :mod:`lugretool.filters.iir`.

References
----------
A. V. Oppenheim, R. W. Schafer, *Discrete-Time Signal Processing*, 3rd ed., sections 7.2-7.3
(bilinear transform, Butterworth and Chebyshev prototypes).
"""

from __future__ import annotations

import math

import numpy as np

#: relative tolerance below which a root's imaginary part counts as zero, and two roots as a
#: conjugate pair (100 x the machine epsilon, as scipy) [-]
_REAL_TOLERANCE = 100 * np.finfo(float).eps


def butterworth_prototype(order: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Zeros (none), poles and gain of the analog Butterworth low-pass, edge 1 rad/s.

    The poles ``-exp(j pi m / (2 N))``, ``m = -N+1, -N+3, ..., N-1``, lie on the left half of
    the unit circle; for an odd order the middle one is exactly ``-1``.
    """
    m = np.arange(-order + 1, order, 2, dtype=np.float64)
    poles = -np.exp(1j * np.pi * m / (2 * order))
    return np.asarray([], dtype=np.float64), poles, 1.0


def chebyshev1_prototype(order: int, ripple: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Zeros (none), poles and gain of the analog Chebyshev type I low-pass, edge 1 rad/s.

    Parameters
    ----------
    order : int
        Order of the filter.
    ripple : float
        Peak-to-peak ripple in the pass band; the edge is where the gain first drops below
        ``-ripple``. [dB]

    Notes
    -----
    ``eps = sqrt(10^(ripple/10) - 1)``, ``mu = asinh(1/eps) / N``; the poles
    ``-sinh(mu + j pi m / (2 N))`` lie on an ellipse; the gain is the product of ``-p``, divided
    by ``sqrt(1 + eps^2)`` for an even order (whose DC gain is ``-ripple``).
    """
    eps = math.sqrt(10 ** (0.1 * ripple) - 1.0)
    mu = 1.0 / order * math.asinh(1 / eps)
    m = np.arange(-order + 1, order, 2, dtype=np.float64)
    theta = np.pi * m / (2 * order)
    poles = -np.sinh(mu + 1j * theta)
    gain = np.real(np.prod(-poles, axis=0))
    if order % 2 == 0:
        gain = gain / math.sqrt(1 + eps * eps)
    return np.asarray([], dtype=np.float64), poles, float(gain)


def digital_lowpass_zpk(
    prototype: tuple[np.ndarray, np.ndarray, float], edge: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """The digital low-pass of an analog prototype: pre-warp, scale, bilinear transform.

    Parameters
    ----------
    prototype : (zeros, poles, gain)
        Analog prototype with its edge at 1 rad/s, no more zeros than poles.
    edge : float
        Edge frequency as a fraction of the Nyquist frequency, in (0, 1). [-]

    Returns
    -------
    zeros, poles, gain
        Of the digital filter (the zeros at infinity moved to ``z = -1``).
    """
    if not 0.0 < edge < 1.0:
        raise ValueError(f"a digital filter's edge must lie in (0, 1) of the Nyquist frequency, not {edge!r}")
    zeros, poles, gain = prototype
    degree = poles.shape[0] - zeros.shape[0]
    if degree < 0:
        raise ValueError("the prototype has more zeros than poles")
    fs = 2.0
    warped = float(2 * fs * np.tan(np.pi * np.asarray(edge, dtype=np.float64) / fs))
    zeros, poles, gain = warped * zeros, warped * poles, gain * warped**degree
    fs2 = 2.0 * fs
    digital_zeros = np.concatenate(((fs2 + zeros) / (fs2 - zeros), -np.ones(degree)))
    digital_poles = (fs2 + poles) / (fs2 - poles)
    digital_gain = gain * np.real(np.prod(fs2 - zeros) / np.prod(fs2 - poles))
    return digital_zeros, digital_poles, float(digital_gain)


def _poly(roots: np.ndarray) -> np.ndarray:
    """Coefficients of ``prod (x - r)``, highest power first; real when the roots come in
    exact conjugate pairs. The products are taken one root at a time, in order."""
    roots = np.atleast_1d(np.asarray(roots))
    if roots.shape[0] == 0:
        return np.asarray(1.0, dtype=np.real(roots).dtype)
    coefficients = np.ones((1,), dtype=roots.dtype)
    one = np.ones_like(roots[0])
    for root in roots:
        coefficients = np.convolve(coefficients, np.stack((one, -root)), mode="full")
    if np.iscomplexobj(coefficients):
        as_complex = np.asarray(roots, dtype=np.complex128)
        if np.all(np.sort(np.imag(as_complex)) == np.sort(np.imag(np.conj(as_complex)))):
            coefficients = np.asarray(np.real(coefficients), copy=True)
    return coefficients


def zpk_to_polynomials(zeros: np.ndarray, poles: np.ndarray, gain: float) -> tuple[np.ndarray, np.ndarray]:
    """Numerator ``b`` and denominator ``a`` (highest power of ``z`` first, ``a[0] = 1``)."""
    zeros, poles = np.asarray(zeros), np.asarray(poles)
    k = np.asarray(gain, dtype=np.result_type(np.real(zeros), np.real(poles), gain))
    b = np.multiply(np.atleast_1d(k), _poly(np.atleast_1d(zeros)))
    a = np.atleast_1d(_poly(poles))
    return b, a


def _split_conjugates(roots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The complex roots (one of each conjugate pair, positive imaginary part, pairs averaged)
    and the real roots, each sorted: by real part, then by the imaginary part's size."""
    z = np.atleast_1d(roots)
    if z.size == 0:
        return z, z
    z = z[np.lexsort((abs(z.imag), z.real))]
    real = abs(z.imag) <= _REAL_TOLERANCE * abs(z)
    zr = z[real].real
    if len(zr) == len(z):
        return np.array([]), zr
    z = z[~real]
    zp = z[z.imag > 0]
    zn = z[z.imag < 0]
    if len(zp) != len(zn):
        raise ValueError("a complex root has no conjugate")
    same_real = np.diff(zp.real) <= _REAL_TOLERANCE * abs(zp[:-1])
    diffs = np.diff(np.concatenate(([0], same_real, [0])))
    starts, stops = np.nonzero(diffs > 0)[0], np.nonzero(diffs < 0)[0]
    for start, stop in zip(starts, stops + 1, strict=True):
        for chunk in (zp[start:stop], zn[start:stop]):
            chunk[...] = chunk[np.lexsort([abs(chunk.imag)])]
    if any(abs(zp - zn.conj()) > _REAL_TOLERANCE * abs(zn)):
        raise ValueError("a complex root has no conjugate")
    return (zp + zn.conj()) / 2, zr


def _nearest(roots: np.ndarray, to: complex, which: str) -> int:
    """Index of the root nearest ``to`` among all (``any``), the real or the complex ones."""
    order = np.argsort(np.abs(roots - to))
    if which == "any":
        return int(order[0])
    mask = np.isreal(roots[order])
    if which == "complex":
        mask = ~mask
    return int(order[np.nonzero(mask)[0][0]])


def _section(zeros: list[complex], poles: list[complex]) -> np.ndarray:
    """One section ``[b0, b1, b2, 1, a1, a2]`` from up to two zeros and poles (gain 1)."""
    section = np.zeros(6)
    b, a = zpk_to_polynomials(np.asarray(zeros), np.asarray(poles), 1)
    section[3 - len(b) : 3] = b
    section[6 - len(a) : 6] = a
    return section


def zpk_to_sections(zeros: np.ndarray, poles: np.ndarray, gain: float) -> np.ndarray:
    """Second-order sections ``(n, 6)`` of a digital filter, rows ``[b0, b1, b2, 1, a1, a2]``.

    Poles and zeros are paired nearest first: the pole closest to the unit circle (the one
    that rings longest) goes into the last section, with the zero nearest it; a real pole left
    alone takes the nearest real zero; an odd order gets a pole and a zero at the origin. The
    gain multiplies the first section's numerator.
    """
    z, p = np.asarray(zeros), np.asarray(poles)
    if len(z) == len(p) == 0:
        return np.asarray([[gain, 0.0, 0.0, 1.0, 0.0, 0.0]])
    p = np.concatenate((p, np.zeros(max(len(z) - len(p), 0))))
    z = np.concatenate((z, np.zeros(max(len(p) - len(z), 0))))
    n_sections = (max(len(p), len(z)) + 1) // 2
    if len(p) % 2 == 1:
        p, z = np.concatenate((p, [0.0])), np.concatenate((z, [0.0]))
    z = np.concatenate(_split_conjugates(z))
    p = np.concatenate(_split_conjugates(p))
    sections = np.zeros((n_sections, 6))

    def worst(candidates: np.ndarray) -> int:
        return int(np.argmin(np.abs(1 - np.abs(candidates))))

    for si in range(n_sections - 1, -1, -1):
        p1_idx = worst(p)
        p1 = p[p1_idx]
        p = np.delete(p, p1_idx)
        if np.isreal(p1) and np.isreal(p).sum() == 0:  # the last real pole
            z1_idx = _nearest(z, p1, "real")
            z1 = z[z1_idx]
            z = np.delete(z, z1_idx)
            sections[si] = _section([z1, 0], [p1, 0])
        elif len(p) + 1 == len(z) and not np.isreal(p1) and np.isreal(p).sum() == 1 and np.isreal(z).sum() == 1:
            # one real pole and one real zero left: this complex pole must take a complex zero
            z1_idx = _nearest(z, p1, "complex")
            z1 = z[z1_idx]
            z = np.delete(z, z1_idx)
            sections[si] = _section([z1, z1.conj()], [p1, p1.conj()])
        else:
            if np.isreal(p1):
                real_idx = np.flatnonzero(np.isreal(p))
                p2_idx = real_idx[worst(p[real_idx])]
                p2 = p[p2_idx]
                p = np.delete(p, p2_idx)
            else:
                p2 = p1.conj()
            if len(z) > 0:
                z1_idx = _nearest(z, p1, "any")
                z1 = z[z1_idx]
                z = np.delete(z, z1_idx)
                if not np.isreal(z1):
                    sections[si] = _section([z1, z1.conj()], [p1, p2])
                elif len(z) > 0:
                    z2_idx = _nearest(z, p1, "real")
                    z2 = z[z2_idx]
                    z = np.delete(z, z2_idx)
                    sections[si] = _section([z1, z2], [p1, p2])
                else:
                    sections[si] = _section([z1], [p1, p2])
            else:
                sections[si] = _section([], [p1, p2])
    sections[0][:3] *= gain
    return sections


def _check_order(order: int) -> None:
    if int(order) != order or order < 1:
        raise ValueError(f"a filter's order must be a positive integer, not {order!r}")


def butterworth_zpk(order: int, edge: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Zeros, poles and gain of the digital Butterworth low-pass of ``order``, -3 dB at ``edge``.

    Parameters
    ----------
    order : int
        Order of the filter.
    edge : float
        Edge frequency as a fraction of the Nyquist frequency, in (0, 1). [-]
    """
    _check_order(order)
    return digital_lowpass_zpk(butterworth_prototype(int(order)), edge)


def chebyshev1_zpk(order: int, ripple: float, edge: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Zeros, poles and gain of the digital Chebyshev type I low-pass of ``order``.

    Parameters
    ----------
    order : int
        Order of the filter.
    ripple : float
        Peak-to-peak ripple in the pass band, positive. [dB]
    edge : float
        Edge of the pass band (where the gain first drops below ``-ripple``) as a fraction of
        the Nyquist frequency, in (0, 1). [-]
    """
    _check_order(order)
    if not ripple > 0.0:
        raise ValueError(f"a Chebyshev filter's ripple must be positive, not {ripple!r} dB")
    return digital_lowpass_zpk(chebyshev1_prototype(int(order), ripple), edge)


def butterworth_sections(order: int, edge: float) -> np.ndarray:
    """Second-order sections ``(ceil(order/2), 6)`` of :func:`butterworth_zpk`."""
    return zpk_to_sections(*butterworth_zpk(order, edge))


def butterworth_polynomials(order: int, edge: float) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator ``(b, a)``, ``order + 1`` each, of :func:`butterworth_zpk`."""
    return zpk_to_polynomials(*butterworth_zpk(order, edge))


def chebyshev1_sections(order: int, ripple: float, edge: float) -> np.ndarray:
    """Second-order sections ``(ceil(order/2), 6)`` of :func:`chebyshev1_zpk`."""
    return zpk_to_sections(*chebyshev1_zpk(order, ripple, edge))
