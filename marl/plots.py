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


def by_step(xs: Sequence[float], ys: Sequence[float]) -> tuple[list[float], list[list[float]]]:
    """The distinct x values in order and the finite y values at each: the episodes that ended at the
    same agent-step (every arena of a batch ends its episode at once) are one point of the mean."""
    groups: dict[float, list[float]] = {}
    for x, y in zip(xs, ys):
        if y == y and y not in (float("inf"), float("-inf")):  # (NaN: a figure the episode lacks)
            groups.setdefault(float(x), []).append(float(y))
    steps = sorted(groups)
    return steps, [groups[x] for x in steps]


def moving_mean(steps: Sequence[float], groups: Sequence[Sequence[float]], window: int) -> list[float]:
    """At each x of ``steps``, the mean of every episode at it and at the ``window - 1`` x values before."""
    out = []
    for i in range(len(steps)):
        values = [y for group in groups[max(0, i - window + 1) : i + 1] for y in group]
        out.append(sum(values) / len(values))
    return out


def curve_figure(series, title: str, references: dict[str, float] | None = None, xlabel: str = "agent-steps"):
    """The matplotlib figure :func:`learning_curve` writes: per panel every episode as a dot
    (labelled :data:`RAW_LABEL`, the band between the lowest and the highest at each agent-step
    shaded), their moving mean as a line through the agent-steps where episodes ended (so episodes
    that end together make one point, not a vertical stroke or a stair), and the reference lines.
    A short run (a few points) keeps its markers on the mean, and a single point still reads."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    references = references or {}
    fig, axes = plt.subplots(len(series), 1, figsize=(7, 2.6 * len(series)), sharex=True, squeeze=False)
    for ax, (name, (xs, ys)) in zip(axes[:, 0], series.items()):
        steps, groups = by_step(xs, ys)
        flat_x = [x for x, group in zip(steps, groups) for _ in group]
        ax.scatter(flat_x, [y for group in groups for y in group], s=7, color="#3465a4", alpha=0.3, lw=0, label=RAW_LABEL)
        if len(steps) > 1:
            ax.fill_between(steps, [min(g) for g in groups], [max(g) for g in groups], color="#3465a4", alpha=0.1, lw=0)
        if steps:
            ax.plot(steps, moving_mean(steps, groups, max(1, len(steps) // 10)), color="#204a87", lw=2.0,
                    marker="o" if len(steps) <= 20 else None, ms=3.5, label=SMOOTH_LABEL)  # fmt: skip
        for key, value in references.items():
            panel, _, label = key.rpartition(": ")
            if panel == name:
                ax.axhline(value, ls="--", lw=1.2, color="#cc0000" if "random" not in label else "#888888", label=label)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8)
    if all(len(set(xs)) <= 1 for xs, _ in series.values()):  # one point: give the x axis some room
        x0 = next((float(xs[0]) for xs, _ in series.values() if len(xs)), 0.0)
        axes[-1, 0].set_xlim(x0 * 0.5, x0 * 1.5 + 1)
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].set_title(title)
    fig.tight_layout()
    return fig
