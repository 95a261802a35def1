"""``lugretool warmup``: compile every kernel into the cache (image builds, CI caches)."""

from __future__ import annotations

from lugretool.cli.console import echo, reports_errors, say


@reports_errors
def warmup() -> None:
    """Compile every numba kernel the commands use into the cache, so that the first real run
    starts at once: run it when building an image, or before caching NUMBA_CACHE_DIR in CI."""
    from lugretool.commands.warmup import warmup_command

    for name, seconds, outcome in warmup_command(say):
        echo(f"{name}: {seconds:.1f} s" + ("" if outcome == "ok" else f" ({outcome})"))
