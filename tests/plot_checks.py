"""Looking inside the figures a plotting function draws (it saves and closes them itself)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def capture_figures(monkeypatch) -> list:
    """Figures passed to ``plt.close`` from now on (kept open, appended to the returned list)."""
    figures: list = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))
    return figures


def drawn_lines(ax) -> dict[str, int]:
    """Label (or ``_lineN``) -> number of points that show: a line of one point shows only with a marker."""
    out = {}
    for k, line in enumerate(ax.get_lines()):
        n = sum(1 for y in line.get_ydata() if y is not None and y == y)
        marker = line.get_marker()
        if n == 1 and (marker in (None, "", " ", "None") or line.get_markersize() <= 0):
            n = 0
        out[line.get_label() if not line.get_label().startswith("_child") else f"_line{k}"] = n
    return out
