"""Self-contained HTML reports with pictures (used by ``graspkit demo`` and the eval commands)."""

from graspkit.report.html import Report, Section, save_figure

__all__ = ["Report", "Section", "save_figure"]
