"""The page every report writes: the interactive HTML page, its Markdown twin and, on request,
static figures.

``figures`` says which static figures are drawn beside the page: ``"none"`` (the default: the
interactive page draws every figure, and the report is written in a fraction of a second),
``"png"`` or ``"svg"`` (matplotlib, for papers; the Markdown report shows them and the HTML page
links them). matplotlib is imported only when a static figure is drawn.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from lugretool.errors import UsageError
from lugretool.report.interactive import InteractivePage

#: the values of ``--figures``
FIGURE_FORMATS = ("none", "png", "svg")


def check_figures(figures: str) -> str:
    """``figures`` if it is one of :data:`FIGURE_FORMATS`; a :class:`UsageError` otherwise."""
    if figures not in FIGURE_FORMATS:
        raise UsageError(f"unknown --figures {figures!r}; expected one of {', '.join(FIGURE_FORMATS)}")
    return figures


class ReportPage(InteractivePage):
    """An :class:`InteractivePage` that also writes its Markdown twin and the static figures asked for.

    Parameters
    ----------
    title : str
        Page title.
    figures : str
        Static figures to draw: ``none``, ``png`` or ``svg``.
    """

    def __init__(self, title: str, figures: str = "none") -> None:
        super().__init__(title)
        self.figures = check_figures(figures)
        self.static_files: list[Path] = []

    def draw(self, draw: Callable[[Path], Path], path: str | Path, caption: str) -> Path | None:
        """Draw a static figure with ``draw(path)`` in the asked format, if any; return its file.

        ``draw`` is one of the matplotlib figure makers of the reports: it gets ``path`` with the
        suffix of the asked format and returns the file it wrote. Nothing is drawn (and
        matplotlib is not imported) with ``figures="none"``.
        """
        if self.figures == "none":
            return None
        from lugretool.report import plots

        with plots.figure_format(self.figures):
            written = Path(draw(Path(path).with_suffix(f".{self.figures}")))
        self.static(written, caption)
        self.static_files.append(written)
        return written

    def write_report(self, directory: str | Path, stem: str = "report") -> list[Path]:
        """Write ``<stem>.html`` and ``<stem>.md`` under ``directory``; return them (HTML first)
        and the static figures drawn."""
        from lugretool._io import atomic_write_text

        directory = Path(directory)
        written = self.write(directory / f"{stem}.html")
        written.append(atomic_write_text(directory / f"{stem}.md", self.markdown(directory)))
        return [*written, *self.static_files]

    @staticmethod
    def files(directory: str | Path, stem: str = "report") -> list[Path]:
        """The pages :meth:`write_report` writes (the static figures come on top)."""
        return [Path(directory) / f"{stem}.html", Path(directory) / f"{stem}.md"]
