"""Filters and derivatives of measured signals, one home for both kinds.

- :mod:`~lugretool.filters.differentiator`: the causal differentiator of the measured position
  that the simulated controller and the replay step one sample at a time (jitted); its names
  are re-exported here;
- :mod:`~lugretool.filters.zero_phase`: offline zero-phase low-passes and central differences
  for identification and validation (forward-backward Butterworth, the EMPS recipe);
- :mod:`~lugretool.filters.iir_design` and :mod:`~lugretool.filters.iir`: the Butterworth and
  Chebyshev type I low-passes those use, and the filters that run them (once, or forward and
  backward), without scipy.signal.
"""

from lugretool.filters.differentiator import (
    BACKWARD,
    LOWPASS,
    STATE_SIZE,
    differentiate,
    differentiate_step,
    differentiator_coefficients,
)

__all__ = ["BACKWARD", "LOWPASS", "STATE_SIZE", "differentiate", "differentiate_step", "differentiator_coefficients"]
