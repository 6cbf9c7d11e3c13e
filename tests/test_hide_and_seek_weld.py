"""The weld grab of hide_and_seek_v1 (``grab_joint="weld"``): a held plank keeps its angle, a turn swings it.

On open floor, one hider grabs a plank by the middle of its west face (facing it, east):
carried, the plank keeps its angle and its place beside the hider; each turn action swings it
by ``turn_step`` about the hider in the heading's direction, so it stays in the hider's sight;
once let go, turns leave it alone; and the pivot grab never turns it with the heading.
"""

import math

import numpy as np
import pytest

from envs import hide_and_seek_v1

OPEN = ["........", "........", "........", "........", "........", "........"]  # 8 x 6 m, no walls
HIDER, PLANK = (3.0, 3.0), (3.6, 3.0)  # the hider 0.05 m off the plank's west face (0.5 m wide, upright)


def act(drive_x=1, drive_y=1, turn=1, grab=1):
    """One hider action; it keeps hold (grab 1) unless told to let go."""
    return np.array([drive_x, drive_y, turn, grab, 0])


def holding(joint):
    env = hide_and_seek_v1.parallel_env(layout=OPEN, n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.0, box_spawn="plan", grab_joint=joint)
    env.reset(seed=0, options={"agent_positions": {"hider_0": HIDER, "seeker_0": (7.5, 5.5)}, "agent_headings": {"hider_0": 0.0},
                               "box_positions": [PLANK], "box_angles": [math.pi / 2]})  # fmt: skip
    step(env, act())
    assert env.holding["hider_0"] == 0
    return env


def step(env, hider, steps=1):
    for _ in range(steps):
        env.step({"hider_0": hider, "seeker_0": act(grab=0)})


def bearing(env) -> float:
    """The direction from the hider to the plank's centre, as a heading (counter-clockwise on the page)."""
    d = env.box_positions[0] - env.agent_positions[0]
    return math.atan2(-d[1], d[0])


def wrapped(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def test_a_welded_plank_keeps_its_angle_and_place_while_carried():
    env = holding("weld")
    offset = env.box_positions[0] - env.agent_positions[0]
    step(env, act(drive_y=0), steps=4)  # north, then a diagonal south-west
    step(env, act(drive_x=0, drive_y=2), steps=4)
    step(env, act(), steps=3)
    assert float(np.hypot(*(env.agent_positions[0] - HIDER))) > 1.0  # it went somewhere
    assert abs(wrapped(float(env.box_angles[0]) - math.pi / 2)) < 0.01
    assert np.allclose(env.box_positions[0] - env.agent_positions[0], offset, atol=0.02)


def test_each_turn_swings_a_welded_plank_by_turn_step_about_its_holder_and_letting_go_frees_it():
    env = holding("weld")
    step_angle = env.config.turn_step
    distance = float(np.hypot(*(env.box_positions[0] - env.agent_positions[0])))
    step(env, act(turn=2), steps=3)  # three turns counter-clockwise on the page
    step(env, act(), steps=4)  # the plank lags its holder's heading a little, then settles
    turned = 3 * step_angle
    assert float(env.agent_headings[0]) == pytest.approx(turned)
    assert wrapped(float(env.box_angles[0]) - (math.pi / 2 - turned)) == pytest.approx(0.0, abs=0.02)  # Pymunk angles run clockwise
    assert wrapped(bearing(env) - turned) == pytest.approx(0.0, abs=0.03)  # swung round with the heading
    assert float(np.hypot(*(env.box_positions[0] - env.agent_positions[0]))) == pytest.approx(distance, abs=0.02)
    assert env.sees_boxes[0, 0]
    step(env, act(turn=0))  # one turn back: the plank follows
    step(env, act(), steps=4)
    assert wrapped(float(env.box_angles[0]) - (math.pi / 2 - 2 * step_angle)) == pytest.approx(0.0, abs=0.02)
    step(env, act(grab=0))  # let go: turning no longer moves it
    assert env.holding["hider_0"] == -1
    angle, centre = float(env.box_angles[0]), env.box_positions[0].copy()
    step(env, act(turn=2, grab=0), steps=3)
    step(env, act(grab=0), steps=2)
    assert float(env.box_angles[0]) == pytest.approx(angle, abs=1e-6) and np.allclose(env.box_positions[0], centre, atol=1e-6)


def test_a_pivot_grab_does_not_turn_the_plank_with_the_heading():
    env = holding("pivot")
    step(env, act(turn=2), steps=3)
    step(env, act(), steps=2)
    assert float(env.agent_headings[0]) == pytest.approx(3 * env.config.turn_step)
    assert float(env.box_angles[0]) == pytest.approx(math.pi / 2, abs=1e-6)
    assert np.allclose(env.box_positions[0], PLANK, atol=1e-6)
