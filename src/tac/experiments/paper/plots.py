"""Matplotlib (Agg) and the grouped bar chart of TA reductions the sections share."""

from __future__ import annotations

import numpy as np


def plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    return pyplot


def bar_reductions(ax, labels, series: dict[str, list[float]], title: str) -> None:
    """Grouped bars of 'TA reduction vs no DC' per label; series named 'paper...' are hatched."""
    n = len(series)
    x = np.arange(len(labels))
    w = 0.8 / max(1, n)
    for i, (name, vals) in enumerate(series.items()):
        hatch = "//" if name.startswith("paper") else None
        ax.bar(x + (i - (n - 1) / 2) * w, vals, w, label=name, hatch=hatch,
               alpha=0.6 if hatch else 0.9)
    ax.axhline(0, color="k", lw=0.6)
    label_bars(ax, labels, "TA reduction vs no DC (%)", title)


def label_bars(ax, labels, ylabel: str, title: str, tick_size: int = 8, legend_size: int = 7,
               **tick_kw) -> None:
    """Ticks at 0..n-1 named `labels`, axis label, title, y grid and legend of a bar chart."""
    ax.set_xticks(np.arange(len(labels)), labels, fontsize=tick_size, **tick_kw)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=legend_size)


def save(fig, path) -> None:
    """Lay out, write at the report's resolution, close."""
    pyplot = plt()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    pyplot.close(fig)
