"""IIR filters run over sampled signals: once forward, or forward and backward (zero phase).

Two forms of the same filters (:mod:`lugretool.filters.iir_design`):

- second-order sections ``(n, 6)``, rows ``[b0, b1, b2, 1, a1, a2]``, each in the transposed
  direct form II (:func:`sosfilt`, its steady state :func:`sosfilt_zi`, and
  :func:`sosfiltfilt`); sections stay accurate for any order and edge;
- the polynomials ``b, a`` of the whole filter, also in the transposed direct form II
  (:func:`lfilter`, :func:`lfilter_zi`, :func:`filtfilt`), as MATLAB's ``filter`` and
  ``filtfilt`` run them (the EMPS recipe).

The forward-backward filters extend the signal at both ends by an odd reflection about its end
samples (``2 x[0] - x[padlen:0:-1]`` before, likewise after), start each pass from the filter's
steady state under a constant input equal to the first sample of that pass, and cut the
extension off again: the result has no phase lag and no start-up transient. The per-sample
recursions are the compiled kernels :func:`_sos_filter` and :func:`_linear_filter`; each
operation is the one :mod:`scipy.signal` performs, in the same order, so the results equal
scipy's to the last bit.

Notes
-----
One section, input ``x``, output ``y``, state ``s1, s2``::

    y  = b0 x + s1
    s1 = b1 x - a1 y + s2
    s2 = b2 x - a2 y

The polynomial form of order ``m`` has ``m`` states: ``y = s[0] + b[0] x``,
``s[i] = s[i+1] + b[i+1] x - a[i+1] y`` and ``s[m-1] = b[m] x - a[m] y``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lugretool._jit import jit


@jit
def _sos_filter(sections: np.ndarray, x: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """Run ``x`` through the ``sections`` in cascade into ``out``; ``state`` ``(n, 2)`` holds
    each section's two delays and is left at their final values."""
    n_sections = sections.shape[0]
    for n in range(x.size):
        value = x[n]
        for s in range(n_sections):
            x_n = value
            value = sections[s, 0] * x_n + state[s, 0]
            state[s, 0] = sections[s, 1] * x_n - sections[s, 4] * value + state[s, 1]
            state[s, 1] = sections[s, 2] * x_n - sections[s, 5] * value
        out[n] = value


@jit
def _linear_filter(b: np.ndarray, a: np.ndarray, x: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """Run ``x`` through ``b, a`` (same length ``m + 1``, ``a[0] = 1``) into ``out``;
    ``state`` (``m`` delays) is left at its final values."""
    taps = b.size
    for k in range(x.size):
        x_k = x[k]
        if taps > 1:
            y_k = state[0] + b[0] * x_k
            for n in range(taps - 2):
                state[n] = state[n + 1] + x_k * b[n + 1] - y_k * a[n + 1]
            state[taps - 2] = x_k * b[taps - 1] - y_k * a[taps - 1]
        else:
            y_k = x_k * b[0]
        out[k] = y_k


def _signal(x: np.ndarray) -> np.ndarray:
    """``x`` as a contiguous 1-D float array (one compiled signature for every caller)."""
    values = np.ascontiguousarray(x, dtype=np.float64)
    if values.ndim != 1:
        raise ValueError(f"a filter takes a 1-D signal, not an array of shape {values.shape}")
    return values


def _sections(sos: np.ndarray) -> np.ndarray:
    sections = np.ascontiguousarray(np.atleast_2d(sos), dtype=np.float64)
    if sections.ndim != 2 or sections.shape[1] != 6:
        raise ValueError(f"second-order sections have shape (n, 6), not {sections.shape}")
    if not np.all(sections[:, 3] == 1):
        raise ValueError("every section's a0 (column 3) must be 1")
    return sections


def sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Filter ``x`` once, forward, by the sections ``sos``.

    Parameters
    ----------
    sos : array (n, 6)
        Second-order sections ``[b0, b1, b2, 1, a1, a2]``. [-]
    x : array
        Samples, in any unit. [unit of the samples]
    zi : array (n, 2), optional
        Initial delays of each section (zeros by default). [unit of the samples]

    Returns
    -------
    y : array
        Filtered samples. [unit of the samples]
    zf : array (n, 2)
        Final delays (the ``zi`` that continues the filter on the next samples). [unit of the
        samples]
    """
    sections = _sections(sos)
    values = _signal(x)
    state = np.zeros((sections.shape[0], 2)) if zi is None else np.array(zi, dtype=np.float64, order="C")
    if state.shape != (sections.shape[0], 2):
        raise ValueError(f"the initial delays have shape {state.shape}, not {(sections.shape[0], 2)}")
    out = np.empty_like(values)
    _sos_filter(sections, values, state, out)
    return out, state


def _normalized(b: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``b, a`` divided by ``a[0]`` and padded with zeros to the same length."""
    b = np.atleast_1d(np.asarray(b, dtype=np.float64))
    a = np.atleast_1d(np.asarray(a, dtype=np.float64))
    if b.ndim != 1 or a.ndim != 1 or b.size == 0 or a.size == 0:
        raise ValueError("the numerator and denominator are non-empty 1-D arrays")
    if a[0] == 0.0:
        raise ValueError("the denominator's first coefficient a[0] must not be 0")
    taps = max(a.size, b.size)
    b = np.concatenate((b, np.zeros(taps - b.size))) / a[0]
    a = np.concatenate((a, np.zeros(taps - a.size))) / a[0]
    return np.ascontiguousarray(b), np.ascontiguousarray(a)


def lfilter(b: np.ndarray, a: np.ndarray, x: np.ndarray, zi: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Filter ``x`` once, forward, by the transfer function ``b(z) / a(z)``.

    Parameters
    ----------
    b, a : array
        Numerator and denominator, highest power of ``z`` first (``a[0] != 0``). [-]
    x : array
        Samples, in any unit. [unit of the samples]
    zi : array, optional
        The ``max(len(a), len(b)) - 1`` initial delays (zeros by default). [unit of the samples]

    Returns
    -------
    y : array
        Filtered samples. [unit of the samples]
    zf : array
        Final delays. [unit of the samples]

    Notes
    -----
    A pure FIR filter (``len(a) == 1``) runs through the same recursion, which scipy replaces
    by a convolution: equal up to round-off there, to the bit otherwise.
    """
    b, a = _normalized(b, a)
    values = _signal(x)
    state = np.zeros(b.size - 1) if zi is None else np.array(zi, dtype=np.float64, order="C")
    if state.shape != (b.size - 1,):
        raise ValueError(f"the initial delays have shape {state.shape}, not {(b.size - 1,)}")
    out = np.empty_like(values)
    _linear_filter(b, a, values, state, out)
    return out, state


def lfilter_zi(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The delays of ``b, a`` in steady state under a unit constant input (its step response's
    end): the solution of ``(I - A^T) zi = b[1:] - a[1:] b[0]``, ``A`` the companion matrix
    of ``a`` (``a``, ``b`` first divided by ``a[0]``). [-]"""
    a = np.atleast_1d(np.asarray(a, dtype=np.float64))
    while a.shape[0] > 1 and a[0] == 0.0:
        a = a[1:]
    b, a = _normalized(b, a)  # a[0] = 1 from here on
    n = b.size
    companion = np.zeros((n - 1, n - 1))
    companion[0, :] = -a[1:]
    companion[np.arange(1, n - 1), np.arange(0, n - 2)] = 1
    return np.linalg.solve(np.eye(n - 1) - companion.T, b[1:] - a[1:] * b[0])


def sosfilt_zi(sos: np.ndarray) -> np.ndarray:
    """The delays ``(n, 2)`` of the sections in steady state under a unit constant input: each
    section's :func:`lfilter_zi` scaled by the DC gain of the sections before it. [-]"""
    sections = _sections(sos)
    zi = np.empty((sections.shape[0], 2))
    scale = 1.0
    for section in range(sections.shape[0]):
        b, a = sections[section, :3], sections[section, 3:]
        zi[section, ...] = scale * lfilter_zi(b, a)
        scale *= np.sum(b) / np.sum(a)
    return zi


def _odd_extension(x: np.ndarray, padlen: int) -> np.ndarray:
    """``x`` with ``padlen`` samples of odd reflection about each end sample before and after."""
    if padlen < 1:
        return x
    left = 2 * x[0:1] - x[padlen:0:-1]
    right = 2 * x[-1:] - x[-2 : -(padlen + 2) : -1]
    return np.concatenate((left, x, right))


def _padded(x: np.ndarray, padlen: int) -> np.ndarray:
    if padlen < 0:
        raise ValueError(f"padlen must be >= 0, not {padlen}")
    if x.size <= padlen:
        raise ValueError(f"the signal has {x.size} samples, it needs more than padlen = {padlen}")
    return _odd_extension(x, padlen)


def _forward_backward(
    run: Callable[[np.ndarray, np.ndarray], np.ndarray], zi: np.ndarray, x: np.ndarray, padlen: int
) -> np.ndarray:
    """``run`` (one forward pass from given delays) over the odd extension of ``x``, then over its
    output reversed, each pass from the steady-state delays ``zi`` scaled by its first sample;
    the extension cut off again."""
    extended = _padded(x, padlen)
    forward = run(extended, zi * extended[0:1])
    y = run(forward[::-1], zi * forward[-1:])[::-1]
    return y[padlen:-padlen].copy() if padlen > 0 else y.copy()


def sosfiltfilt(sos: np.ndarray, x: np.ndarray, padlen: int | None = None) -> np.ndarray:
    """Filter ``x`` forward and backward by the sections ``sos`` (zero phase, squared gain).

    Parameters
    ----------
    sos : array (n, 6)
        Second-order sections ``[b0, b1, b2, 1, a1, a2]``. [-]
    x : array
        Samples on a uniform grid, in any unit; more than ``padlen`` of them. [unit of the samples]
    padlen : int, optional
        Samples of odd extension at each end; by default ``3 (2 n + 1 - k)``, ``k`` the
        smaller of the counts of zero ``b2`` and of zero ``a2`` (first-order sections).

    Returns
    -------
    array
        Filtered samples. [unit of the samples]
    """
    sections = _sections(sos)
    values = _signal(x)
    if padlen is None:
        taps = 2 * sections.shape[0] + 1
        taps -= min(int((sections[:, 2] == 0).sum()), int((sections[:, 5] == 0).sum()))
        padlen = 3 * taps
    return _forward_backward(lambda x, zi: sosfilt(sections, x, zi)[0], sosfilt_zi(sections), values, padlen)


def filtfilt(b: np.ndarray, a: np.ndarray, x: np.ndarray, padlen: int | None = None) -> np.ndarray:
    """Filter ``x`` forward and backward by ``b(z) / a(z)`` (zero phase, squared gain).

    Parameters
    ----------
    b, a : array
        Numerator and denominator, highest power of ``z`` first. [-]
    x : array
        Samples on a uniform grid, in any unit; more than ``padlen`` of them. [unit of the samples]
    padlen : int, optional
        Samples of odd extension at each end; by default ``3 max(len(a), len(b))``.

    Returns
    -------
    array
        Filtered samples. [unit of the samples]
    """
    values = _signal(x)
    b = np.atleast_1d(np.asarray(b, dtype=np.float64))
    a = np.atleast_1d(np.asarray(a, dtype=np.float64))
    if padlen is None:
        padlen = 3 * max(len(a), len(b))
    return _forward_backward(lambda x, zi: lfilter(b, a, x, zi)[0], lfilter_zi(b, a), values, padlen)
