"""Sensitivity sweeps: a grid and/or a Monte Carlo over any parameter, one tidy table of runs.

:mod:`~lugretool.sweep.spec` reads a sweep file (TOML), :mod:`~lugretool.sweep.run` runs it on
an :mod:`~lugretool.executor` and builds the table, :mod:`~lugretool.sweep.sensitivity` says how
much each metric and each finding of the paper moves with each parameter.
"""
