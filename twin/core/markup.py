"""Reports in Markdown (figure files beside it) and self-contained HTML (images embedded),
rendered from one list of blocks so the two never disagree. A figure goes out in the
command's figure style (PNG, SVG or PDF); a browser shows no PDF inside a page, so the
HTML of a PDF figure embeds a PNG drawing of it."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass

from twin.core.rendering import figure_bytes, figure_name, figure_png


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2


@dataclass(frozen=True)
class Paragraph:
    text: str


@dataclass(frozen=True)
class Table:
    header: list[str]
    rows: list[list]
    digits: int = 6  # significant digits of float cells


@dataclass(frozen=True)
class Figure:
    filename: str
    caption: str
    data: bytes  # the file, in the format its name ends with
    preview: bytes | None = None  # a PNG of it where a browser cannot show the file (PDF)


def figure_block(stem: str, caption: str, fig) -> Figure:
    """A report figure drawn in the current figure style."""
    name = figure_name(stem)
    return Figure(name, caption, figure_bytes(fig), figure_png(fig) if name.endswith(".pdf") else None)


Block = Heading | Paragraph | Table | Figure


def _cell(value, digits: int = 6) -> str:
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return "—" if value is None else str(value)


def markdown(title: str, blocks: list[Block]) -> str:
    lines = [f"# {title}", ""]
    for block in blocks:
        if isinstance(block, Heading):
            lines += [f"{'#' * block.level} {block.text}", ""]
        elif isinstance(block, Paragraph):
            lines += [block.text, ""]
        elif isinstance(block, Table):
            lines.append("| " + " | ".join(block.header) + " |")
            lines.append("|" + "---|" * len(block.header))
            lines += ["| " + " | ".join(_cell(v, block.digits).replace("|", "\\|") for v in row) + " |"
                      for row in block.rows]
            lines.append("")
        else:
            shown = f"[{block.caption} (PDF)]" if block.preview is not None else f"![{block.caption}]"
            lines += [f"{shown}({block.filename})", "", f"*{block.caption}*", ""]
    return "\n".join(lines)


def html_page(title: str, blocks: list[Block]) -> str:
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
             "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto;line-height:1.45}"
             "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;"
             "text-align:right}th{background:#eef}img{max-width:100%}figcaption{font-style:italic}</style>",
             f"</head><body><h1>{html.escape(title)}</h1>"]
    for block in blocks:
        if isinstance(block, Heading):
            parts.append(f"<h{block.level}>{html.escape(block.text)}</h{block.level}>")
        elif isinstance(block, Paragraph):
            parts.append(f"<p>{html.escape(block.text)}</p>")
        elif isinstance(block, Table):
            head = "".join(f"<th>{html.escape(h)}</th>" for h in block.header)
            body = "".join("<tr>" + "".join(f"<td>{html.escape(_cell(v, block.digits))}</td>" for v in row) + "</tr>"
                           for row in block.rows)
            parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        else:
            kind, image = (("svg+xml", block.data) if block.filename.endswith(".svg") else
                           ("png", block.data if block.preview is None else block.preview))
            data = base64.b64encode(image).decode()
            parts.append(f"<figure><img alt='{html.escape(block.caption)}' src='data:image/{kind};base64,{data}'>"
                         f"<figcaption>{html.escape(block.caption)}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def report_files(title: str, blocks: list[Block], stem: str = "report") -> dict[str, bytes]:
    """report.md, report.html and every figure's file, ready for write_run_dir."""
    files = {f"{stem}.md": markdown(title, blocks).encode(), f"{stem}.html": html_page(title, blocks).encode()}
    files.update({b.filename: b.data for b in blocks if isinstance(b, Figure)})
    return files
