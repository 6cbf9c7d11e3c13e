"""Pictures of results: learning curves as PNG (matplotlib, headless Agg backend)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from marl.files import write_atomic


def learning_curve(
    path: str | os.PathLike,
    series: dict[str, tuple[Sequence[float], Sequence[float]]],
    title: str,
    references: dict[str, float] | None = None,
    xlabel: str = "agent-steps",
) -> Path:
    """One panel per series (x values, y values); optional horizontal reference lines by panel name.

    ``references`` maps ``"panel: label"`` (split at the last ": ") to a y value drawn as a dashed line in that panel.
    """
    fig = curve_figure(series, title, references, xlabel)  # (selects the headless backend first)
    import matplotlib.pyplot as plt

    def write(tmp: Path) -> None:
        fig.savefig(tmp, format="png", dpi=110)

    try:
        return write_atomic(path, write)
    finally:
        plt.close(fig)


#: Legend labels of the two lines of every panel.
RAW_LABEL = "each episode"
SMOOTH_LABEL = "moving mean"


def curve_figure(series, title: str, references: dict[str, float] | None = None, xlabel: str = "agent-steps"):
    """The matplotlib figure :func:`learning_curve` writes: per panel the raw line (one point per
    episode, labelled :data:`RAW_LABEL`), its moving mean and the reference lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    references = references or {}
    fig, axes = plt.subplots(len(series), 1, figsize=(7, 2.6 * len(series)), sharex=True, squeeze=False)
    for ax, (name, (xs, ys)) in zip(axes[:, 0], series.items()):
        ax.plot(xs, ys, color="#3465a4", lw=1.2, alpha=0.35, label=RAW_LABEL)
        if len(ys) >= 5:
            k = max(1, len(ys) // 20)
            smooth = [sum(ys[max(0, i - k) : i + 1]) / len(ys[max(0, i - k) : i + 1]) for i in range(len(ys))]
            ax.plot(xs, smooth, color="#204a87", lw=2.0, label=SMOOTH_LABEL)
        for key, value in references.items():
            panel, _, label = key.rpartition(": ")
            if panel == name:
                ax.axhline(value, ls="--", lw=1.2, color="#cc0000" if "random" not in label else "#888888", label=label)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].set_title(title)
    fig.tight_layout()
    return fig
