"""Rendering a report document to Markdown (images beside it) and HTML: PNG figures embedded
as base64, animations (WebP, GIF, MP4) referenced beside the page, so that it stays small."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass
from pathlib import Path

from workbench.report.tables import Table


@dataclass(frozen=True)
class Heading:
    """A section heading."""

    text: str
    level: int = 2


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of plain text."""

    text: str


@dataclass(frozen=True)
class Bullets:
    """A bulleted list."""

    items: tuple[str, ...]


@dataclass(frozen=True)
class Figure:
    """An image (PNG, or an animation: WebP, GIF, MP4) with a caption."""

    caption: str
    path: Path

    @property
    def animated(self) -> bool:
        """Whether it is an animation (referenced by the HTML page, not embedded)."""
        return self.path.suffix in (".webp", ".gif", ".mp4")


Block = Heading | Paragraph | Bullets | Table | Figure


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks: list[Block], folder: Path) -> str:
    """Markdown text; figure paths relative to ``folder``."""
    lines: list[str] = []
    for block in blocks:
        if isinstance(block, Heading):
            lines += [f"{'#' * block.level} {block.text}", ""]
        elif isinstance(block, Paragraph):
            lines += [block.text, ""]
        elif isinstance(block, Bullets):
            lines += [f"- {item}" for item in block.items] + [""]
        elif isinstance(block, Table):
            lines += [f"**{block.title}**", ""]
            lines.append("| " + " | ".join(_md_cell(h) for h in block.headers) + " |")
            lines.append("|" + "|".join("---" for _ in block.headers) + "|")
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in block.rows]
            if not block.rows:
                lines.append("| " + " | ".join("-" for _ in block.headers) + " |")
            lines.append("")
            if block.note:
                lines += [f"*{block.note}*", ""]
        elif isinstance(block, Figure):
            rel = block.path.relative_to(folder) if block.path.is_relative_to(folder) else block.path
            lines += [f"![{block.caption}]({rel.as_posix()})", "", f"*{block.caption}*", ""]
    return "\n".join(lines).rstrip() + "\n"


STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 0.3em 0 1.2em; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
p.title { font-weight: bold; margin-bottom: 0.2em; }
p.note { font-style: italic; color: #555; margin-top: 0; }
figure { margin: 1em 0 2em; } figure img, figure video { max-width: 100%; }
figcaption { font-style: italic; color: #555; }
"""


def to_html(blocks: list[Block], title: str, folder: Path | None = None) -> str:
    """An HTML page: PNG images embedded, animations referenced relative to ``folder`` (the page's)."""
    esc = html.escape
    parts = [
        f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>{esc(title)}</title>',
        f"<style>{STYLE}</style></head><body>",
    ]
    for block in blocks:
        if isinstance(block, Heading):
            parts.append(f"<h{block.level}>{esc(block.text)}</h{block.level}>")
        elif isinstance(block, Paragraph):
            parts.append(f"<p>{esc(block.text)}</p>")
        elif isinstance(block, Bullets):
            parts.append("<ul>" + "".join(f"<li>{esc(i)}</li>" for i in block.items) + "</ul>")
        elif isinstance(block, Table):
            parts.append(
                f'<p class="title">{esc(block.title)}</p><table><tr>'
                + "".join(f"<th>{esc(h)}</th>" for h in block.headers)
                + "</tr>"
            )
            for row in block.rows:
                parts.append("<tr>" + "".join(f"<td>{esc(str(c))}</td>" for c in row) + "</tr>")
            parts.append("</table>")
            if block.note:
                parts.append(f'<p class="note">{esc(block.note)}</p>')
        elif isinstance(block, Figure) and block.animated:
            inside = folder is not None and block.path.is_relative_to(folder)
            src = esc((block.path.relative_to(folder) if inside else block.path).as_posix())
            media = (
                f'<video src="{src}" autoplay loop muted controls></video>'
                if block.path.suffix == ".mp4"
                else f'<img alt="{esc(block.caption)}" src="{src}">'
            )
            parts.append(f"<figure>{media}<figcaption>{esc(block.caption)}</figcaption></figure>")
        elif isinstance(block, Figure):
            data = base64.b64encode(block.path.read_bytes()).decode()
            parts.append(
                f'<figure><img alt="{esc(block.caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{esc(block.caption)}</figcaption></figure>"
            )
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
