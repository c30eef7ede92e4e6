"""A small HTML report writer: sections of text, tables and PNG images, written atomically.

Figures are matplotlib figures (the Agg backend, no display needed) or image arrays.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.io.atomic import atomic_path, write_text

_CSS = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
h1{border-bottom:2px solid #345}h2{color:#345;margin-top:2em}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.3em .7em;text-align:right}
th{background:#eef}td:first-child,th:first-child{text-align:left}
figure{display:inline-block;margin:.5em;vertical-align:top}figcaption{font-size:.9em;color:#555;max-width:520px}
img{max-width:520px;border:1px solid #ccc}.meta{color:#777;font-size:.9em}pre{background:#f6f6f6;padding:.5em}
"""


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "item"


def save_figure(fig_or_image: Any, path: str | Path, dpi: int = 100) -> Path:
    """Save a matplotlib figure, or an image array (``(H, W)`` or ``(H, W, 3)``, uint8 or [0, 1]), as PNG."""
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        if hasattr(fig_or_image, "savefig"):
            import matplotlib.pyplot as plt

            fig_or_image.savefig(tmp, dpi=dpi, bbox_inches="tight", format="png")
            plt.close(fig_or_image)
        else:
            import matplotlib.image

            arr = np.asarray(fig_or_image)
            matplotlib.image.imsave(tmp, arr, format="png", cmap="viridis" if arr.ndim == 2 else None)
    return path


@dataclass
class Section:
    title: str
    report: "Report"
    parts: list[str] = field(default_factory=list)

    def text(self, text: str) -> "Section":
        self.parts.append(f"<p>{html.escape(text)}</p>")
        return self

    def code(self, text: str) -> "Section":
        self.parts.append(f"<pre>{html.escape(text)}</pre>")
        return self

    def table(self, headers: list[str], rows: list[list[Any]]) -> "Section":
        head = "".join(f"<th>{html.escape(str(h))}</th>" for h in headers)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in r) + "</tr>" for r in rows)
        self.parts.append(f"<table><tr>{head}</tr>{body}</table>")
        return self

    def image(self, name: str, fig_or_image: Any, caption: str = "") -> Path:
        """Save a figure as ``images/<section>-<name>.png`` and show it in this section."""
        rel = Path("images") / f"{_slug(self.title)}-{_slug(name)}.png"
        path = save_figure(fig_or_image, self.report.out_dir / rel)
        cap = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
        self.parts.append(f'<figure><img src="{rel.as_posix()}" alt="{html.escape(name)}">{cap}</figure>')
        return path


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


class Report:
    """An HTML report in ``out_dir/index.html`` with its images in ``out_dir/images/``."""

    def __init__(self, title: str, out_dir: str | Path) -> None:
        self.title = title
        self.out_dir = Path(out_dir)
        self.sections: list[Section] = []

    def section(self, title: str) -> Section:
        s = Section(title, self)
        self.sections.append(s)
        return s

    def write(self) -> Path:
        from graspkit._version import __version__

        stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        toc = "".join(f'<li><a href="#{_slug(s.title)}">{html.escape(s.title)}</a></li>' for s in self.sections)
        body = "".join(f'<h2 id="{_slug(s.title)}">{html.escape(s.title)}</h2>' + "".join(s.parts)
                       for s in self.sections)
        page = (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(self.title)}</title>"
                f"<style>{_CSS}</style></head><body><h1>{html.escape(self.title)}</h1>"
                f"<p class='meta'>graspkit {__version__}, {stamp}</p><ul>{toc}</ul>{body}</body></html>\n")
        return write_text(self.out_dir / "index.html", page)
