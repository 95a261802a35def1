"""Zero-phase filters and derivatives of sampled signals, shared by every identification.

Two recipes:

- :func:`zero_phase_derivatives`: a Butterworth low-pass run forward and backward on the
  position, then central differences on the actual time stamps (plateau detection, valve
  pressure rates);
- :func:`published_idim_columns` and :func:`matlab_decimate`: the EMPS benchmark recipe
  (Janot, Gautier, Brunot 2019, ``Script_IDIM_LS.m``): a 4th-order Butterworth applied forward
  and backward to the position, central differences for velocity and acceleration, border
  samples dropped, then each column decimated as MATLAB's ``decimate`` does (an 8th-order
  Chebyshev type I low-pass at 0.8 of the new Nyquist frequency, forward and backward, keeping
  the samples that end on the last one).
"""

from __future__ import annotations

import numpy as np

from lugretool.errors import IdentificationError
from lugretool.filters.iir import filtfilt, sosfiltfilt
from lugretool.filters.iir_design import butterworth_polynomials, butterworth_sections, chebyshev1_sections


def sample_rate(time: np.ndarray) -> float:
    """Median sample rate of ``time`` [s]. [Hz]"""
    dt = np.diff(np.asarray(time, float))
    dt = dt[dt > 0]
    if dt.size == 0:
        raise IdentificationError("the log has fewer than two distinct time stamps")
    return 1.0 / float(np.median(dt))


def zero_phase_lowpass(values: np.ndarray, cutoff: float, rate: float, order: int = 2) -> np.ndarray:
    """Butterworth low-pass run forward and backward (``filtfilt``): no phase lag.

    Parameters
    ----------
    values : array
        Samples on a (near) uniform grid, in any unit. [unit of the samples]
    cutoff : float
        Cutoff frequency; capped at 0.45 of the Nyquist frequency. [Hz]
    rate : float
        Sample rate. [Hz]
    order : int
        Order of the Butterworth filter (the effective order is twice this).
    """
    values = np.asarray(values, float)
    wn = min(cutoff / (0.5 * rate), 0.45)
    sos = butterworth_sections(order, wn)
    padlen = min(3 * (2 * order + 1) * 4, values.size - 1)
    if values.size < 4:
        return values.copy()
    return sosfiltfilt(sos, values, padlen=padlen)


def zero_phase_derivatives(
    time: np.ndarray, position: np.ndarray, cutoff: float, order: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Filtered position, velocity and acceleration of a position record (zero phase).

    The position is low-passed by :func:`zero_phase_lowpass`, then differentiated twice by
    central differences on the actual time stamps. [m, m/s, m/s^2]
    """
    time = np.asarray(time, float)
    rate = sample_rate(time)
    smooth = zero_phase_lowpass(position, cutoff, rate, order)
    velocity = np.gradient(smooth, time)
    acceleration = np.gradient(velocity, time)
    return smooth, velocity, acceleration


def central_difference(values: np.ndarray, period: float) -> np.ndarray:
    """Central differences with one-sided ends, as ``diffcent.m`` of the EMPS recipe. [unit/s]

    ``[(y1 - y0), (y2 - y0)/2, ..., (y[n-1] - y[n-3])/2, (y[n-1] - y[n-2])] / period``.
    """
    y = np.asarray(values, float)
    if y.size < 3:
        raise IdentificationError(f"{y.size} samples are too few for central differences (need 3)")
    out = np.empty_like(y)
    out[0] = y[1] - y[0]
    out[1:-1] = 0.5 * (y[2:] - y[:-2])
    out[-1] = y[-1] - y[-2]
    return out / period


def butterworth_filtfilt(values: np.ndarray, cutoff: float, rate: float, order: int = 4) -> np.ndarray:
    """Butterworth low-pass of ``order`` (transfer-function form, as MATLAB ``butter``) run
    forward and backward with odd extension of ``3 (order)`` samples (MATLAB ``filtfilt``).

    Parameters
    ----------
    values : array
        Samples on a uniform grid, in any unit. [unit of the samples]
    cutoff : float
        Cutoff frequency, below the Nyquist frequency. [Hz]
    rate : float
        Sample rate. [Hz]
    order : int
        Order of the filter (the effective order is twice this).
    """
    nyquist = 0.5 * rate
    if not (0 < cutoff < nyquist):
        raise IdentificationError(
            f"filter cutoff {cutoff:g} Hz must lie between 0 and the Nyquist frequency {nyquist:g} Hz"
        )
    b, a = butterworth_polynomials(order, cutoff / nyquist)
    y = np.asarray(values, float)
    padlen = 3 * (max(len(a), len(b)) - 1)
    if y.size <= padlen:
        raise IdentificationError(f"{y.size} samples are too few for the filter (need more than {padlen})")
    return filtfilt(b, a, y, padlen=padlen)


def matlab_decimate(values: np.ndarray, factor: int) -> np.ndarray:
    """Decimate by ``factor`` as MATLAB's ``decimate`` does (IIR, the default).

    The signal is low-passed forward and backward by an 8th-order Chebyshev type I filter
    (0.05 dB ripple) with its edge at ``0.8 / factor`` of the Nyquist frequency (the filter of
    :func:`scipy.signal.decimate` with ``ftype="iir"``, here in second-order sections so that
    large factors stay stable; 24 samples of odd extension at each end), then every ``factor``-th sample is kept
    so that the last one is: MATLAB keeps samples ``nbeg, nbeg + r, ...`` (1-based) with
    ``nbeg = r - (r ceil(n / r) - n)``.
    """
    y = np.asarray(values, float)
    r = int(factor)
    if r < 1:
        raise IdentificationError(f"decimation factor {factor} must be >= 1")
    if r == 1:
        return y.copy()
    sos = chebyshev1_sections(8, 0.05, 0.8 / r)  # sections: stable for any factor
    padlen = 3 * 8
    if y.size <= padlen:
        raise IdentificationError(f"{y.size} samples are too few to decimate by {r} (need more than {padlen})")
    filtered = sosfiltfilt(sos, y, padlen=padlen)
    n = y.size
    first = r - (r * -(-n // r) - n) - 1  # 0-based
    return filtered[first::r]


def published_idim_columns(
    position: np.ndarray, rate: float, cutoff: float, order: int = 4, border: int = 50
) -> tuple[np.ndarray, np.ndarray, np.ndarray, slice]:
    """Velocity and acceleration of the EMPS recipe, and the rows kept.

    The position is filtered by :func:`butterworth_filtfilt`, differentiated twice by
    :func:`central_difference`; the first ``border`` samples are dropped (``q_f(n_border:N)``
    of ``Script_IDIM_LS.m``, which keeps 1-based rows from ``n_border`` on). Returns the
    filtered position [m], velocity [m/s], acceleration [m/s^2] of the rows kept, and the slice
    that selects the same rows of any other channel.
    """
    period = 1.0 / rate
    q = butterworth_filtfilt(position, cutoff, rate, order)
    dq = central_difference(q, period)
    ddq = central_difference(dq, period)
    keep = slice(max(border - 1, 0), None)
    return q[keep], dq[keep], ddq[keep], keep
