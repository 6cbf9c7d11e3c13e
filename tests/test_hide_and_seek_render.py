"""hide-and-seek frames (headless): teams, boxes, the phase bar, the floor of each episode's plan (v0's
walls drawn by cell); ``marl render hide_and_seek`` end to end, by subprocess."""

import math
import subprocess
import sys

import numpy as np
from PIL import Image

from envs import hide_and_seek_v0, hide_and_seek_v1
from envs.hide_and_seek import drawing
from marl import render as rendering

IDLE = np.array([1, 1, 1, 0, 0])


def test_frames_show_teams_boxes_by_lock_state_and_the_phase_bar():
    env = hide_and_seek_v0.parallel_env(
        layout=["........", "........", "........", "........"], n_boxes=2, prep_fraction=0.0, max_cycles=4,
        render_mode="rgb_array",
    )
    env.reset(
        seed=0,
        options={
            "agent_positions": {"hider_0": (1.0, 1.5), "hider_1": (1.0, 3.0), "seeker_0": (7.0, 1.5), "seeker_1": (7.0, 3.0)},
            "agent_headings": {"hider_0": 0.0, "hider_1": math.pi / 2, "seeker_0": math.pi, "seeker_1": -math.pi / 2},
            "box_positions": [(2.0, 1.5), (5.0, 3.5)],
        },
    )
    env.step({"hider_0": np.array([1, 1, 1, 0, 1]), "hider_1": IDLE, "seeker_0": IDLE, "seeker_1": IDLE})
    assert env.box_locks == ["hider", None]
    frame = env.render()
    s = rendering.DEFAULT_SCALE
    assert frame.shape[1:] == (8 * s, 3) and frame.shape[0] > 4 * s and frame.dtype == np.uint8  # the plan, then the key
    def pixel(x, y):
        return tuple(frame[int(y * s), int(x * s)])
    # Box 0 locked by hiders (pixel off its centre, clear of the padlock mark), box 1 free.
    assert pixel(2.3, 1.5) == drawing.HIDER_LOCK_RGB
    assert pixel(5.3, 3.3) == drawing.BOX_RGB
    # Agents in their team colours, next to their centres (the heading tick runs through the centre).
    assert pixel(1.0, 1.5 + 0.15) == drawing.HIDER_RGB
    assert pixel(7.0, 1.5 + 0.15) == drawing.SEEKER_RGB
    # One of four steps taken, all of them play: the first quarter of the phase bar is green.
    assert tuple(frame[1, 3]) == drawing.PLAY_RGB and tuple(frame[1, 8 * s - 3]) != drawing.PLAY_RGB
    # A translucent seeker cone tints the floor in front of seeker_1 (facing south).
    below = pixel(7.0, 3.8)
    assert below != rendering.FLOOR_RGB and below[0] > below[2]


def test_render_without_mode_returns_none_and_rooms_frames_change_with_the_plan():
    assert hide_and_seek_v0.parallel_env().render() is None
    env = hide_and_seek_v0.parallel_env(layout="rooms", render_mode="rgb_array")
    env.reset(seed=0)
    a = env.render()
    plans = {env.plan.rows}
    seed = 1
    while env.plan.rows in plans:
        env.reset(seed=seed)
        seed += 1
    assert a.shape == env.render().shape and not np.array_equal(a, env.render())


def test_marl_render_hide_and_seek_writes_pngs_and_a_gif(tmp_path):
    out = tmp_path / "frames"
    result = subprocess.run(
        [sys.executable, "-m", "marl.app.cli", "render", "hide_and_seek", "--steps", "12", "--max-cycles", "10",
         "--hiders", "1", "--seekers", "2", "--boxes", "1", "--out", str(out), "--no-mp4"],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert len(list(out.glob("frame_*.png"))) == 13  # the reset state, 12 steps (a reset after 10)
    with Image.open(out / "episode.gif") as gif:
        assert gif.n_frames == 13
    bad = subprocess.run(
        [sys.executable, "-m", "marl.app.cli", "render", "hide_and_seek", "--hiders", "0", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert bad.returncode == 2 and "--hiders: must lie in [1," in bad.stderr and "Traceback" not in bad.stderr


def test_frames_follow_the_plan_of_each_episode_and_v0_draws_walls_by_cell():
    from envs.hide_and_seek import drawing
    env = hide_and_seek_v1.parallel_env(layout="rooms", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    env.reset(seed=1)  # a new random plan
    fresh = hide_and_seek_v1.parallel_env(layout="rooms", render_mode="rgb_array")
    fresh.reset(seed=1)
    np.testing.assert_array_equal(env.render(), fresh.render())
    v0 = hide_and_seek_v0.parallel_env(render_mode="rgb_array")
    v0.reset(seed=0)
    v0.render()
    np.testing.assert_array_equal(np.asarray(v0._floor_cache[1]), np.asarray(drawing.floor(v0.plan)))  # thick walls: by cell
    v1 = hide_and_seek_v1.parallel_env(render_mode="rgb_array")
    v1.reset(seed=0)
    v1.render()
    np.testing.assert_array_equal(np.asarray(v1._floor_cache[1]), np.asarray(drawing.floor(v1.plan, v1.arena.static_boxes)))


def test_frames_carry_a_key_and_a_caption_that_follows_the_phase():
    """Every mark of the frame has a swatch in the band below it, and the caption says the step and
    the phase: a frame reads without the README (issue 32)."""
    env = hide_and_seek_v1.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    s = rendering.DEFAULT_SCALE
    plan_h = env.plan.height * s
    frames = {}
    while env.agents:
        frame = env.render()
        frames.setdefault(env.in_preparation, frame)
        env.step({a: IDLE for a in env.agents})
    band = frames[True][plan_h:]
    assert len(band) >= 3 * rendering.CAPTION_LINE
    colours = {tuple(c) for c in band.reshape(-1, 3)}
    for what, colour, _ in drawing.LEGEND:
        assert colour in colours, what
    assert [w for w, _, _ in drawing.LEGEND][:2] == ["hider", "seeker"]
    assert drawing.status(env, False) == ("step 80/80", "play", "no hider seen")
    assert not np.array_equal(frames[True][plan_h:], frames[False][plan_h:])  # the caption changed with the phase
