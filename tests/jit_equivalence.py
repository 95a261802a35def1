"""Shared by the model tests: compiled and plain-Python execution give the same numbers."""

from __future__ import annotations

import numba


def public_jitted(module) -> list[str]:
    """Names of the public numba functions defined in ``module``."""
    return sorted(
        name
        for name, obj in vars(module).items()
        if not name.startswith("_")
        and isinstance(obj, numba.core.registry.CPUDispatcher)
        and obj.py_func.__module__ == module.__name__
    )


def same(a, b) -> bool:
    """Equal, or within 1e-15 relative (tuples element by element)."""
    if isinstance(a, tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return a == b or abs(a - b) <= 1e-15 * max(abs(a), abs(b))


def assert_jit_matches_python(module, name: str, rows) -> None:
    """numba (fastmath off) and the interpreter evaluate the same IEEE operations."""
    function = getattr(module, name)
    for args in rows:
        compiled, plain = function(*args), function.py_func(*args)
        assert same(compiled, plain), (name, args, compiled, plain)
