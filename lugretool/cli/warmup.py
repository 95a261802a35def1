"""``lugretool warmup``: compile every kernel into the cache (image builds, CI caches)."""

from __future__ import annotations

from lugretool.cli.console import INPUT_KERNELS, KERNELS, echo, reports_errors, say, warn


@reports_errors
def warmup() -> None:
    """Compile every numba kernel the commands use into the cache, so that the first real run
    starts at once: run it when building an image, or before caching NUMBA_CACHE_DIR in CI."""
    import importlib

    from lugretool._jit import needs_compile
    from lugretool.commands.warmup import warmup_command

    for name, seconds, outcome in warmup_command(say):
        echo(f"{name}: {seconds:.1f} s" + ("" if outcome == "ok" else f" ({outcome})"))
    named = dict.fromkeys(path for table in (KERNELS, INPUT_KERNELS) for paths in table.values() for path in paths)
    left = [
        path
        for path in named
        if needs_compile(getattr(importlib.import_module(path.split(":")[0]), path.split(":")[1]))
    ]
    if left:  # a kernel no step reached (or caching is off): its first real run compiles it
        warn(f"not compiled into the cache: {', '.join(left)}")
