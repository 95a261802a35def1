"""Pure model math: numba-compilable scalar functions, one per equation of docs/model.md.

Nothing here knows about files, pandas or the CLI. Every function is compiled with
:func:`lugretool._jit.jit` and is callable from Python as it is; the uncompiled version is at
``function.py_func``.
"""
