"""The ``lugretool`` command line: :data:`app` (typer) and :func:`main`, the entry point."""

from lugretool.cli.app import app, main

__all__ = ["app", "main"]
