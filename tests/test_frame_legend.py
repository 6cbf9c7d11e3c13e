"""Frames a person can read (issue 12): a caption band with the step, deliveries and collisions and a
legend; robot colours that cannot be taken for a station, the carried part or the collision dot;
the learning curve's legend names the raw line."""

import numpy as np
import pytest

from envs import warehouse_v0
from marl import plots
from envs.warehouse import drawing
from envs.warehouse import report as warehouse_report
from marl import render as rendering


def lab(rgb) -> np.ndarray:
    """sRGB (0-255) to CIELAB (D65)."""
    c = np.asarray(rgb, dtype=float) / 255.0
    c = np.where(c > 0.04045, ((c + 0.055) / 1.055) ** 2.4, c / 12.92)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]) @ c
    xyz = xyz / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def delta_e(a, b) -> float:
    return float(np.linalg.norm(lab(a) - lab(b)))


@pytest.mark.parametrize("colour", rendering.ROBOT_PALETTE)
def test_robot_colours_cannot_be_mistaken_for_stations_parts_or_collisions(colour):
    for name, source in (("PICKUP_RGB", drawing), ("DROP_RGB", drawing), ("LOAD_RGB", rendering), ("CONTACT_RGB", rendering)):
        assert delta_e(colour, getattr(source, name)) >= 40, name
    for name in ("FLOOR_RGB", "WALL_RGB"):
        assert delta_e(colour, getattr(rendering, name)) >= 30, name
    others = [c for c in rendering.ROBOT_PALETTE if c != colour]
    assert min(delta_e(colour, c) for c in others) >= 20  # and robots apart from each other


def run_frames(steps, seed=0):
    env = warehouse_v0.parallel_env(layout="garment", n_robots=4, render_mode="rgb_array")
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    frames, kpis = [env.render()], [env.kpis()]
    for _ in range(steps):
        env.step({a: int(rng.integers(5)) for a in env.agents})
        frames.append(env.render())
        kpis.append(env.kpis())
    return env, frames, kpis


def test_frames_carry_a_caption_band_with_a_legend_below_the_floor():
    env, frames, _ = run_frames(3)
    plan_h = env.plan.height * rendering.DEFAULT_SCALE
    frame = frames[-1]
    assert frame.shape[1] == env.plan.width * rendering.DEFAULT_SCALE
    band = frame[plan_h:]
    assert len(band) >= rendering.CAPTION_LINE  # a band below the plan ...
    colours = {tuple(c) for c in band.reshape(-1, 3)}
    assert rendering.CAPTION_RGB in colours and rendering.CAPTION_TEXT_RGB in colours  # ... with text
    for _, colour, _ in drawing.LEGEND:
        assert colour in colours  # ... and a swatch of every legend entry
    assert (band.reshape(-1, 3) != rendering.CAPTION_RGB).any(axis=1).mean() < 0.5  # mostly background


def test_the_caption_follows_the_step_and_the_counts():
    env, frames, kpis = run_frames(40, seed=3)
    plan_h = env.plan.height * rendering.DEFAULT_SCALE
    bands = [f[plan_h:] for f in frames]
    assert not np.array_equal(bands[0], bands[1])  # the step number changed
    # Two frames of one episode with the same step text but other counts cannot exist; the same
    # counts at the same step give the same band (the caption is drawn from state only).
    _, again, _ = run_frames(40, seed=3)
    assert all(np.array_equal(a[plan_h:], b[plan_h:]) for a, b in zip(frames, again))
    assert kpis[-1]["collisions"] > 0


def test_the_learning_curve_legend_names_the_raw_line():
    xs = list(range(0, 1000, 50))
    series = {"return / agent": (xs, [0.1 * i for i in range(len(xs))]), "deliveries / episode": (xs, list(range(len(xs))))}
    fig = plots.curve_figure(series, "t", {"deliveries / episode: random": 1.0})
    try:
        for ax in fig.axes:
            labels = [t.get_text() for t in ax.get_legend().get_texts()]
            assert labels[:2] == [plots.RAW_LABEL, plots.SMOOTH_LABEL]
        assert [t.get_text() for t in fig.axes[1].get_legend().get_texts()][2] == "random"
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_the_moving_mean_is_a_line_through_the_steps_and_a_short_run_still_reads():
    """16 arenas end their episodes at the same agent-step: the mean is one point there (no
    vertical stroke, no stair), and a run of one or two checkpoints still shows its points (issue 32)."""
    xs = [4096 * (1 + i // 16) for i in range(16 * 12)]
    ys = [float(i % 16 + i // 16) for i in range(len(xs))]
    fig = plots.curve_figure({"deliveries / episode": (xs, ys)}, "t")
    try:
        (mean,) = [line for line in fig.axes[0].get_lines() if line.get_label() == plots.SMOOTH_LABEL]
        steps = list(mean.get_xdata())
        assert steps == sorted(set(xs))  # one point per agent-step, in order
        assert list(mean.get_ydata())[0] == sum(ys[:16]) / 16
        assert mean.get_marker() == "o"  # 12 points: each marked
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
    fig = plots.curve_figure({"hidden fraction": ([5120] * 16, [i / 16 for i in range(16)])}, "t")
    try:
        low, high = fig.axes[0].get_xlim()
        assert low < 5120 < high and high - low > 1000  # a single checkpoint is not squeezed onto the frame
    finally:
        plt.close(fig)
    assert plots.moving_mean([1, 2, 3], [[1.0, 3.0], [5.0], [7.0]], 2) == [2.0, 3.0, 6.0]


def test_value_and_traffic_maps_name_their_colour_bar_and_key_their_outlines():
    from marl.heatmap import draw_traffic
    from marl.valuemap import BACKGROUND

    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1)
    recorder = warehouse_report.traffic_recorder(env)
    image = np.asarray(draw_traffic({"random": recorder}))
    key_rows = image[-40:]  # the key under the colour bar: a swatch for each station outline
    colours = {tuple(c) for c in key_rows.reshape(-1, 3)}
    for rgb, label in drawing.STATION_OUTLINES.values():
        assert rgb in colours, label
    assert BACKGROUND in colours
