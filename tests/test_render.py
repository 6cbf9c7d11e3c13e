"""Headless frames: shape, dtype, content (the contacts of a collision marked), determinism; frame files."""

import os

import numpy as np
from PIL import Image

from envs import warehouse_v0
from envs.warehouse import drawing
from marl import render as rendering
from marl.files import write_atomic


def frames(seed, steps=20):
    env = warehouse_v0.parallel_env(layout="garment", n_robots=4, render_mode="rgb_array")
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [env.render()]
    for _ in range(steps):
        env.step({a: int(rng.integers(5)) for a in env.agents})
        out.append(env.render())
    return env, out


def test_frames_need_no_display():
    # A fresh interpreter with no display and no SDL driver set: drawing must still work.
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    code = (
        "from envs import warehouse_v0\n"
        "e = warehouse_v0.parallel_env(render_mode='rgb_array'); e.reset(seed=0)\n"
        "f = e.render(); print(f.shape, f.dtype)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    plan = warehouse_v0.parallel_env().plan
    frame = warehouse_v0.parallel_env(render_mode="rgb_array")
    frame.reset(seed=0)
    height = frame.render().shape[0]  # the plan and its caption band
    assert height > plan.height * rendering.DEFAULT_SCALE
    assert result.stdout.strip() == f"({height}, {plan.width * rendering.DEFAULT_SCALE}, 3) uint8"


def test_frames_show_walls_stations_and_robots():
    env, fs = frames(0)
    frame = fs[-1]
    colours = {tuple(c) for c in frame.reshape(-1, 3)}
    assert rendering.WALL_RGB in colours and drawing.PICKUP_RGB in colours and drawing.DROP_RGB in colours
    for i in range(4):
        assert rendering.robot_colour(i) in colours
    assert frame.std() > 10  # not blank


def test_robots_drawn_where_they_are():
    env, fs = frames(0, steps=0)
    x, y = env.robot_positions[0] * rendering.DEFAULT_SCALE
    assert tuple(fs[0][int(y), int(x)]) == rendering.robot_colour(0)


def test_frames_deterministic_for_a_seed_and_changing_over_time():
    _, a = frames(3)
    _, b = frames(3)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], a[-1])


def test_render_without_mode_returns_none():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1)
    env.reset(seed=0)
    assert env.render() is None


def test_png_and_gif_written_atomically_and_readable(tmp_path):
    _, fs = frames(1, steps=5)
    png = rendering.save_png(fs[0], tmp_path / "f.png")
    gif = rendering.save_gif(fs, tmp_path / "e.gif", fps=8)
    assert np.array_equal(np.asarray(Image.open(png).convert("RGB")), fs[0])
    with Image.open(gif) as im:
        assert im.n_frames == len(fs)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.gif", "f.png"]  # no temp files left


def test_failed_write_raises_and_leaves_the_previous_file_intact(tmp_path):
    import pytest

    from marl.files import write_json

    target = tmp_path / "x.png"
    _, fs = frames(1, steps=0)
    rendering.save_png(fs[0], target)
    before = target.read_bytes()

    def boom(tmp):
        tmp.write_bytes(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_atomic(target, boom)
    assert target.read_bytes() == before  # byte for byte
    assert [p.name for p in tmp_path.iterdir()] == ["x.png"]  # no temporary file left
    # The same through the JSON writer: a value it cannot write fails before the old file is touched.
    data = tmp_path / "m.json"
    write_json(data, {"a": 1})
    with pytest.raises(TypeError):
        write_json(data, {"a": object()})
    assert data.read_text() == '{\n  "a": 1\n}\n' and sorted(p.name for p in tmp_path.iterdir()) == ["m.json", "x.png"]


def test_mp4_written_when_an_ffmpeg_writer_is_installed(tmp_path):
    import pytest

    pytest.importorskip("imageio_ffmpeg", reason="MP4 needs the video extra")
    import imageio.v2 as imageio

    _, fs = frames(2, steps=7)
    path = rendering.save_mp4(fs, tmp_path / "e.mp4", fps=8)
    reader = imageio.get_reader(path)
    assert reader.count_frames() == len(fs)
    h, w = fs[0].shape[:2]
    assert reader.get_meta_data()["size"] == (w + w % 2, h + h % 2)
    assert [p.name for p in tmp_path.iterdir()] == ["e.mp4"]


def test_frames_mark_the_contacts_of_a_collision():
    from marl.render import CONTACT_RGB

    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2, slip=0.0, render_mode="rgb_array")
    env.reset(seed=0, options={"start_cells": [(2, 0), (2, 1)]})
    def red_pixels() -> int:
        return int(np.all(env.render() == np.array(CONTACT_RGB, dtype=np.uint8), axis=-1).sum())

    before = red_pixels()  # the legend's swatch only
    env.step({"robot_0": 4, "robot_1": 3})  # head on: east into west
    assert env.arena.contact_points
    assert red_pixels() > before
