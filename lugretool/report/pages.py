"""Markdown and self-contained HTML pages built from the same blocks (headings, tables, images)."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path
from typing import Any

from lugretool._io import atomic_write_text

_NUMBER = re.compile(r"^[-+]?[0-9.,eE+\- %\[\]]+$")


def _cell(text: str) -> str:
    css = " class='num'" if _NUMBER.match(text) else ""
    return f"<td{css}>{html.escape(text)}</td>"


class Page:
    """A report page: a list of blocks rendered to Markdown and to one HTML file."""

    def __init__(self, title: str):
        self.title = title
        # (kind, value): the value's shape depends on the kind (see the methods below)
        self.blocks: list[tuple[str, Any]] = []

    def heading(self, text: str, level: int = 2) -> None:
        self.blocks.append(("heading", (level, text)))

    def text(self, text: str) -> None:
        self.blocks.append(("text", text))

    def table(self, header: list[str], rows: list[list[str]]) -> None:
        self.blocks.append(("table", (header, rows)))

    def image(self, path: Path, caption: str) -> None:
        self.blocks.append(("image", (Path(path), caption)))

    def markdown(self, base: Path) -> str:
        lines = [f"# {self.title}", ""]
        for kind, value in self.blocks:
            if kind == "heading":
                level, text = value
                lines += ["#" * level + " " + text, ""]
            elif kind == "text":
                lines += [value, ""]
            elif kind == "table":
                header, rows = value
                lines.append("| " + " | ".join(header) + " |")
                lines.append("|" + "---|" * len(header))
                lines += ["| " + " | ".join(row) + " |" for row in rows]
                lines.append("")
            elif kind == "image":
                path, caption = value
                lines += [f"![{caption}]({path.relative_to(base).as_posix()})", ""]
        return "\n".join(lines)

    def html(self) -> str:
        parts = [
            "<!DOCTYPE html><html><head><meta charset='utf-8'>",
            f"<title>{html.escape(self.title)}</title>",
            "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
            "table{border-collapse:collapse;margin:1em 0;font-size:90%}"
            "td,th{border:1px solid #bbb;padding:3px 8px;text-align:left}"
            "th{background:#eee}td.num{text-align:right;font-variant-numeric:tabular-nums}"
            "img{max-width:100%}figcaption{color:#555;font-size:90%}</style></head><body>",
            f"<h1>{html.escape(self.title)}</h1>",
        ]
        for kind, value in self.blocks:
            if kind == "heading":
                level, text = value
                parts.append(f"<h{level}>{html.escape(text)}</h{level}>")
            elif kind == "text":
                parts.append(f"<p>{html.escape(value)}</p>")
            elif kind == "table":
                header, rows = value
                parts.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>")
                for row in rows:
                    parts.append("<tr>" + "".join(_cell(c) for c in row) + "</tr>")
                parts.append("</table>")
            elif kind == "image":
                path, caption = value
                data = base64.b64encode(path.read_bytes()).decode("ascii")
                mime = "image/svg+xml" if path.suffix.lower() == ".svg" else "image/png"
                parts.append(
                    f"<figure><img alt='{html.escape(caption)}' "
                    f"src='data:{mime};base64,{data}'>"
                    f"<figcaption>{html.escape(caption)}</figcaption></figure>"
                )
        parts.append("</body></html>")
        return "\n".join(parts)

    @staticmethod
    def files(directory: Path, stem: str = "report") -> list[Path]:
        """The files :meth:`write` writes."""
        return [Path(directory) / f"{stem}.html", Path(directory) / f"{stem}.md"]

    def write(self, directory: Path, stem: str = "report") -> list[Path]:
        """Write ``<stem>.html`` (images embedded) and ``<stem>.md`` (images linked)."""
        directory = Path(directory)
        html_path = atomic_write_text(directory / f"{stem}.html", self.html())
        md_path = atomic_write_text(directory / f"{stem}.md", self.markdown(directory))
        return [html_path, md_path]
