"""Physics and rules of hide-and-seek (v0 unless a test names v1): grab (held for steps, one grab),
lock and unlock (counted by team; unlocking takes unlock_steps in a row; v0 locks when every agent
presses at once), floor friction, turning and diagonal drives, the preparation phase (seekers
pinned rigid, even for a single step), the play area, a whole seeded episode."""

import math

import numpy as np
import pytest

from envs import hide_and_seek_v0, hide_and_seek_v1

EAST, NORTH, WEST, SOUTH = 0.0, math.pi / 2, math.pi, -math.pi / 2
OPEN = ["........", "........", "........", "........", "........"]  # 8 x 5 m, no walls


def act(drive_x=1, drive_y=1, turn=1, grab=0, lock=0):
    return np.array([drive_x, drive_y, turn, grab, lock])


IDLE = act()
WEST_DRIVE = act(drive_x=0)


def placed(hider, seeker, box, headings=(EAST, WEST), **kwargs):
    kwargs = {"prep_fraction": 0.0, "max_cycles": 200, **kwargs}
    env = hide_and_seek_v0.parallel_env(layout=OPEN, n_hiders=1, n_seekers=1, n_boxes=1, **kwargs)
    env.reset(
        seed=0,
        options={
            "agent_positions": {"hider_0": hider, "seeker_0": seeker},
            "agent_headings": {"hider_0": headings[0], "seeker_0": headings[1]},
            "box_positions": [box],
        },
    )
    return env


def run(env, hider=IDLE, seeker=IDLE, steps=1):
    out = None
    for _ in range(steps):
        out = env.step({"hider_0": hider, "seeker_0": seeker})
    return out


# --- grab -------------------------------------------------------------------------------


def test_grab_pulls_the_box_along_and_without_it_the_box_stays():
    env = placed(hider=(3.0, 2.5), seeker=(7.5, 0.5), box=(4.0, 2.5))  # gap 0.25 m: within reach
    start_gap = env.box_positions[0, 0] - env.agent_positions[0, 0]
    run(env, hider=act(drive_x=0, grab=1), steps=10)
    assert env.holding == {"hider_0": 0, "seeker_0": -1}
    assert env.box_positions[0, 0] < 4.0 - 1.0  # dragged west by more than a metre
    assert env.box_positions[0, 0] - env.agent_positions[0, 0] == pytest.approx(start_gap, abs=0.1)
    _, _, _, _, infos = run(env, hider=act(grab=0))
    assert env.holding["hider_0"] == -1 and (infos["hider_0"]["grabs_hider"], infos["hider_0"]["grabs_seeker"]) == (1, 0)

    free = placed(hider=(3.0, 2.5), seeker=(7.5, 0.5), box=(4.0, 2.5))
    run(free, hider=WEST_DRIVE, steps=10)  # the same walk away, not holding: the box does not follow
    assert free.box_positions[0].tolist() == [4.0, 2.5]


def test_a_released_box_stops_by_floor_friction():
    env = placed(hider=(1.0, 2.5), seeker=(7.5, 0.5), box=(2.0, 2.5))
    run(env, hider=act(drive_x=2), steps=8)  # push it east
    moved = env.box_positions[0, 0] - 2.0
    assert moved > 1.0
    run(env, hider=act(drive_x=0), steps=1)  # step back: nobody pushes any more
    run(env, steps=4)
    resting = env.box_positions[0].copy()
    run(env, steps=5)
    assert env.box_positions[0].tolist() == resting.tolist()
    assert np.abs(env.arena.box_bodies[0].velocity).max() == 0.0


def test_only_a_box_in_sight_and_in_reach_can_be_grabbed():
    behind = placed(hider=(3.0, 2.5), seeker=(7.5, 0.5), box=(4.0, 2.5), headings=(WEST, WEST))
    run(behind, hider=act(grab=1))
    assert behind.holding["hider_0"] == -1  # in reach but behind the hider's back
    far = placed(hider=(2.0, 2.5), seeker=(7.5, 0.5), box=(4.0, 2.5))  # gap 1.25 m
    run(far, hider=act(grab=1))
    assert far.holding["hider_0"] == -1
    near = placed(hider=(3.0, 2.5), seeker=(7.5, 0.5), box=(4.0, 2.5))
    run(near, hider=act(grab=1))
    assert near.holding["hider_0"] == 0


# --- lock -------------------------------------------------------------------------------


def locked_by_hider():
    """Hider north of the box facing south; seeker east of it facing west, within reach."""
    env = placed(hider=(4.0, 1.5), seeker=(5.0, 2.5), box=(4.0, 2.5), headings=(SOUTH, WEST))
    _, _, _, _, infos = run(env, hider=act(lock=1))
    assert env.box_locks == ["hider"]
    assert (infos["seeker_0"]["locks_hider"], infos["seeker_0"]["locks_seeker"]) == (1, 0)
    assert (infos["hider_0"]["locked_boxes_hider"], infos["hider_0"]["locked_boxes_seeker"]) == (1, 0)
    return env


def test_a_box_locked_by_hiders_cannot_be_moved_grabbed_or_unlocked_by_seekers():
    env = locked_by_hider()
    start = env.box_positions[0].copy()
    for step in range(20):  # push west with all its force, grabbing and pressing lock on and off
        run(env, hider=IDLE, seeker=act(drive_x=0, grab=1, lock=step % 2))
        assert env.box_locks == ["hider"]
        assert env.holding["seeker_0"] == -1
    assert env.sees_boxes[1, 0]  # the seeker did see it all along
    assert np.abs(env.box_positions[0] - start).max() < 1e-3
    seeker_obs = env.step({"hider_0": IDLE, "seeker_0": IDLE})[0]["seeker_0"]
    assert seeker_obs[17 + 7 : 17 + 9].tolist() == [0.0, 1.0]  # locked, by the other team


def test_hiders_unlock_their_box_and_then_seekers_can_push_it():
    env = locked_by_hider()
    run(env, hider=act(lock=1))  # still pressed: not a new press, nothing changes
    assert env.box_locks == ["hider"]
    run(env, hider=act(lock=0))
    run(env, hider=act(lock=1))  # a new press by the locking team unlocks
    assert env.box_locks == [None]
    run(env, hider=act(drive_y=0), steps=3)  # the hider steps north, out of the box's way
    start = env.box_positions[0, 0]
    run(env, seeker=WEST_DRIVE, steps=10)
    assert env.box_positions[0, 0] < start - 0.5


def test_locking_releases_a_grab_and_a_locked_box_cannot_be_grabbed():
    env = placed(hider=(3.0, 2.5), seeker=(5.0, 2.5), box=(4.0, 2.5))
    run(env, hider=act(grab=1))
    assert env.holding["hider_0"] == 0
    run(env, hider=act(grab=1), seeker=act(lock=1))  # the seeker locks the box the hider holds
    assert env.box_locks == ["seeker"] and env.holding["hider_0"] == -1
    run(env, hider=act(grab=1), steps=3)
    assert env.holding["hider_0"] == -1


# --- preparation phase and rewards ------------------------------------------------------------


def test_seekers_are_frozen_during_preparation_and_rewards_are_zero():
    env = hide_and_seek_v0.parallel_env(layout="quadrant", max_cycles=50, prep_fraction=0.4)  # 20 steps
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    seekers = slice(2, 4)
    start, heading = env.agent_positions[seekers], env.agent_headings[seekers]
    for step in range(20):
        actions = {a: rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents}
        actions["seeker_0"] = act(drive_x=2, drive_y=2, turn=2, grab=1, lock=step % 2)  # whatever they do
        _, rewards, _, _, infos = env.step(actions)
        assert set(rewards.values()) == {0.0}
        assert infos["seeker_0"]["preparation"] and infos["seeker_0"]["grabs_seeker"] == 0
        assert env.agent_positions[seekers].tolist() == start.tolist()
        assert env.agent_headings[seekers].tolist() == heading.tolist()
    assert not env.in_preparation
    for _ in range(10):
        _, rewards, _, _, infos = env.step({a: rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents})
        assert not infos["seeker_0"]["preparation"]
        assert rewards["hider_0"] in (1.0, -1.0) and rewards["seeker_0"] == -rewards["hider_0"]
        assert sum(rewards.values()) == 0.0
    assert np.abs(env.agent_positions[seekers] - start).max() > 0.1  # free to move once play starts


def test_a_seeker_pinned_in_preparation_barely_yields_to_a_pushing_hider_and_springs_back():
    env = placed(hider=(3.0, 2.5), seeker=(3.7, 2.5), box=(7.5, 4.5), prep_fraction=0.5)
    run(env, hider=act(drive_x=2), seeker=act(drive_x=2), steps=10)  # both push east, into the seeker
    assert np.abs(env.agent_positions[1] - (3.7, 2.5)).max() < 0.02
    run(env, hider=act(drive_x=0), steps=3)
    assert np.abs(env.agent_positions[1] - (3.7, 2.5)).max() < 1e-3


def test_box_movement_during_preparation_is_reported():
    env = placed(hider=(1.0, 2.5), seeker=(7.5, 0.5), box=(2.0, 2.5), prep_fraction=0.5)
    _, _, _, _, infos = run(env, hider=act(drive_x=2), steps=6)
    moved = env.box_positions[0, 0] - 2.0
    assert moved > 0.3
    assert infos["hider_0"]["box_movement_prep"] == pytest.approx(moved, rel=1e-6)


def test_leaving_the_play_area_costs_ten():
    env = hide_and_seek_v0.parallel_env(layout=OPEN, n_boxes=0, prep_fraction=0.0, max_cycles=10)
    # hider_0 starts beyond the west boundary wall (x in [-1, 0]): outside the play area.
    env.reset(seed=0, options={"agent_positions": {"hider_0": (-2.0, 2.5)}})
    _, rewards, _, _, infos = env.step({a: IDLE for a in env.agents})
    assert infos["hider_0"]["out_of_play_area"] and not infos["hider_1"]["out_of_play_area"]
    assert rewards["hider_0"] == rewards["hider_1"] - 10.0
    assert rewards["seeker_0"] == -rewards["hider_1"]


# --- a whole seeded episode -------------------------------------------------------------------


@pytest.mark.parametrize("layout", ["quadrant", "rooms"])
def test_a_seeded_random_episode_moves_every_agent_and_plays_after_preparation(layout):
    env = hide_and_seek_v0.parallel_env(layout=layout, max_cycles=120, prep_fraction=0.25)
    start, _ = env.reset(seed=7)
    actions_rng = np.random.default_rng(1234)
    steps = 0
    while env.agents:
        obs, _, _, _, infos = env.step({a: actions_rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents})
        steps += 1
    assert steps == 120
    assert all(np.abs(start[agent][3:5] - obs[agent][3:5]).max() > 0.01 for agent in start)  # every agent moved
    assert infos["hider_0"]["play_steps"] == 90  # play followed the 30 preparation steps


# --- turning, holding, locks by team (hide_and_seek_v1 unless named) -------------------------------


def test_turning_and_a_diagonal_drive_read_back_in_the_observation():
    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=0, prep_fraction=0.0, max_cycles=20)
    env.reset(seed=0, options={"agent_positions": {"hider_0": (7.0, 8.0), "seeker_0": (10.5, 2.5)},
                               "agent_headings": {"hider_0": 0.0, "seeker_0": math.pi / 2}})
    layout = env.observation_layout
    step = env.config.turn_step
    for k in range(1, 4):
        # the hider drives east and south at once and turns counter-clockwise; the seeker turns clockwise
        obs, *_ = env.step({"hider_0": np.array([2, 2, 2, 0, 0]), "seeker_0": np.array([1, 1, 0, 0, 0])})
        np.testing.assert_allclose(obs["hider_0"][layout.slice("heading")], [math.cos(k * step), math.sin(k * step)], atol=1e-6)
        a = math.pi / 2 - k * step
        np.testing.assert_allclose(obs["seeker_0"][layout.slice("heading")], [math.cos(a), math.sin(a)], atol=1e-6)
    # a diagonal drive is shortened to top speed: x and y each at 1 / sqrt(2) of it
    np.testing.assert_allclose(obs["hider_0"][layout.slice("velocity")], [math.sqrt(0.5), math.sqrt(0.5)], atol=2e-3)
    np.testing.assert_allclose(obs["seeker_0"][layout.slice("velocity")], [0.0, 0.0], atol=1e-6)  # no drive: braked


def plank_scene():
    """A hider 2 m from the top left corners, facing east, a plank 1.2 m ahead of it (within reach, in sight)."""
    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.5, max_cycles=10)
    env.reset(seed=0, options={"agent_positions": {"hider_0": (2.0, 2.0), "seeker_0": (10.0, 10.0)},
                               "agent_headings": {"hider_0": 0.0, "seeker_0": 0.0},
                               "box_positions": [[3.2, 2.0]], "box_angles": [0.0]})
    return env


def test_holding_a_box_is_one_grab_and_locking_it_shows_in_infos_and_state():
    env = plank_scene()
    for _ in range(3):  # grab held for three steps: one grab, the box held throughout
        _, _, _, _, infos = env.step({"hider_0": np.array([1, 1, 1, 1, 0]), "seeker_0": IDLE})
        assert infos["hider_0"]["holding"] == 0 and (infos["hider_0"]["grabs_hider"], infos["hider_0"]["grabs_seeker"]) == (1, 0)
    _, _, _, _, infos = env.step({"hider_0": np.array([1, 1, 1, 0, 1]), "seeker_0": IDLE})  # let go, lock it
    assert infos["hider_0"]["holding"] == -1 and (infos["hider_0"]["locks_hider"], infos["hider_0"]["locks_seeker"]) == (1, 0)
    assert (infos["hider_0"]["locked_boxes_hider"], infos["hider_0"]["locked_boxes_seeker"]) == (1, 0)
    state = env.state()
    assert state.shape == env.state_space.shape == (2 + 2 * 8 + 8,) and state.dtype == np.float32
    np.testing.assert_allclose(state[:2], [1.0, 4 / 10])  # still preparing (4 of 5 steps), time 4 / max_cycles
    np.testing.assert_allclose(state[2:10], [1, 2 / 12, 2 / 12, 0, 0, 1, 0, 0], atol=1e-6)  # the hider, holding nothing
    np.testing.assert_allclose(state[-8:], [3.2 / 12, 2 / 12, 0, 0, 1, 0, 1, 0], atol=1e-3)  # the plank, locked by hiders


def test_unlocking_takes_unlock_steps_in_a_row():
    env = plank_scene()
    _, _, _, _, infos = env.step({"hider_0": np.array([1, 1, 1, 0, 1]), "seeker_0": IDLE})
    assert (infos["hider_0"]["locked_boxes_hider"], infos["hider_0"]["locked_boxes_seeker"]) == (1, 0)
    for k in range(1, env.config.unlock_steps + 1):
        _, _, _, _, infos = env.step({"hider_0": np.array([1, 1, 1, 0, 2]), "seeker_0": IDLE})
        unlocked = k == env.config.unlock_steps
        assert (infos["hider_0"]["locked_boxes_hider"], infos["hider_0"]["locked_boxes_seeker"]) == (0 if unlocked else 1, 0), k
        assert (infos["hider_0"]["unlocks_hider"], infos["hider_0"]["unlocks_seeker"]) == (int(unlocked), 0), k


def test_a_box_a_seeker_locks_counts_for_the_seekers():
    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.0, max_cycles=30)
    env.reset(seed=0, options={"agent_positions": {"seeker_0": (2.0, 2.0), "hider_0": (10.0, 10.0)},
                               "agent_headings": {"seeker_0": 0.0, "hider_0": 0.0},
                               "box_positions": [[3.2, 2.0]], "box_angles": [0.0]})
    _, _, _, _, infos = env.step({"seeker_0": np.array([1, 1, 1, 0, 1]), "hider_0": IDLE})
    assert (infos["hider_0"]["locked_boxes_hider"], infos["hider_0"]["locked_boxes_seeker"]) == (0, 1)
    assert (infos["hider_0"]["locks_hider"], infos["hider_0"]["locks_seeker"]) == (0, 1)


def test_v0_locks_when_every_agent_presses_at_once():
    env = hide_and_seek_v0.parallel_env(n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.0)
    env.reset(seed=0, options={"agent_positions": {"hider_0": (2.0, 2.0), "seeker_0": (10.0, 10.0)},
                               "agent_headings": {"hider_0": 0.0, "seeker_0": 0.0},
                               "box_positions": [[3.0, 2.0]], "box_angles": [0.0]})
    press = np.array([1, 1, 1, 0, 1])
    _, _, _, _, infos = env.step({"hider_0": press, "seeker_0": press.copy()})  # both press: the hider's box locks
    assert (infos["hider_0"]["locked_boxes_hider"], infos["hider_0"]["locked_boxes_seeker"]) == (1, 0)


def test_seekers_are_pinned_rigid_through_a_single_preparation_step():
    import pymunk

    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=0, prep_fraction=0.1, max_cycles=10)  # one preparation step
    env.reset(seed=0)
    assert env.arena.bodies[1].body_type == pymunk.Body.KINEMATIC
    env.step({"hider_0": IDLE, "seeker_0": IDLE})
    assert env.arena.bodies[1].body_type == pymunk.Body.DYNAMIC  # let go when play starts
