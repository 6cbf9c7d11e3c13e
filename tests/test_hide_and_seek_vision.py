"""Line of sight and vision cones of hide-and-seek in hand-placed scenes, and the rewards and infos that
follow: nothing paid in preparation, then a point a step to the team that is seen or unseen, and who
was seen, hider by hider; ``use_compiled`` as the senses' switch.

Also checks the batched numpy ray casts against Pymunk's own segment queries on random states.
"""

import math

import numpy as np
import pymunk
import pytest

from envs import hide_and_seek_v0, hide_and_seek_v1

IDLE = np.array([1, 1, 1, 0, 0])
EAST, NORTH, WEST = 0.0, math.pi / 2, math.pi

# 10 x 5, one wall cell at row 2, column 4 (x in [4, 5], y in [2, 3]).
SCENE = ["..........", "..........", "....#.....", "..........", ".........."]
SEEKER_AT = (1.5, 2.5)
PARKED_BOX = (9.5, 0.5)  # out of every sight line below


def scene(hider_xy, seeker_heading=EAST, box_xy=PARKED_BOX, **kwargs):
    """One hider, one seeker, one box, placed by hand; no preparation phase."""
    env = hide_and_seek_v0.parallel_env(
        layout=SCENE, n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.0, max_cycles=20, **kwargs
    )
    obs, infos = env.reset(
        seed=0,
        options={
            "agent_positions": {"hider_0": hider_xy, "seeker_0": SEEKER_AT},
            "agent_headings": {"hider_0": WEST, "seeker_0": seeker_heading},
            "box_positions": [box_xy],
        },
    )
    return env, obs, infos


SEEN = [
    pytest.param((7.5, 0.5), EAST, PARKED_BOX, id="in-cone-clear-above-the-wall"),
    pytest.param((7.5, 4.5), EAST, PARKED_BOX, id="in-cone-clear-below-the-wall"),
    pytest.param((1.5, 0.5), NORTH, PARKED_BOX, id="straight-ahead-north"),
]
HIDDEN = [
    pytest.param((7.5, 2.5), EAST, PARKED_BOX, id="behind-the-wall"),
    pytest.param((7.5, 4.5), EAST, (4.5, 3.5), id="behind-a-box"),
    pytest.param((0.5, 2.5), EAST, PARKED_BOX, id="behind-the-seeker"),
    pytest.param((1.5, 0.5), EAST, PARKED_BOX, id="90-degrees-off-the-heading"),
    pytest.param((7.5, 0.5), WEST, PARKED_BOX, id="seeker-facing-away"),
]


@pytest.mark.parametrize("hider_xy, heading, box_xy", SEEN)
def test_hider_in_the_cone_with_a_clear_line_is_seen_and_hiders_lose(hider_xy, heading, box_xy):
    env, obs, infos = scene(hider_xy, heading, box_xy)
    assert env.sees_agents[1, 0]  # seeker_0 (index 1) sees hider_0 (index 0)
    assert infos["hider_0"]["seen"] and infos["seeker_0"]["seen"] and infos["hider_0"]["hider_seen"]
    slot = obs["seeker_0"][11:17]  # the seeker's one other-agent slot: team, visible, dx, dy, dvx, dvy
    assert slot[0] == 1.0 and slot[1] == 1.0
    span = 10.0
    assert slot[2:4] == pytest.approx(((hider_xy[0] - SEEKER_AT[0]) / span, (hider_xy[1] - SEEKER_AT[1]) / span), abs=1e-6)
    _, rewards, _, _, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
    assert rewards == {"hider_0": -1.0, "seeker_0": 1.0}
    assert infos["hider_0"]["hidden_fraction"] == 0.0


@pytest.mark.parametrize("hider_xy, heading, box_xy", HIDDEN)
def test_hider_behind_cover_or_outside_the_cone_is_not_seen_and_hiders_win(hider_xy, heading, box_xy):
    env, obs, infos = scene(hider_xy, heading, box_xy)
    assert not env.sees_agents[1, 0]
    assert not infos["hider_0"]["seen"] and not infos["hider_0"]["hider_seen"]
    slot = obs["seeker_0"][11:17]
    assert slot.tolist() == [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # only the team flag survives the mask
    _, rewards, _, _, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
    assert rewards == {"hider_0": 1.0, "seeker_0": -1.0}
    assert infos["hider_0"]["hidden_fraction"] == 1.0


def test_the_same_spot_is_hidden_by_a_box_and_seen_without_it():
    hidden, _, _ = scene((7.5, 4.5), EAST, (4.5, 3.5))
    seen, _, _ = scene((7.5, 4.5), EAST, PARKED_BOX)
    assert not hidden.sees_agents[1, 0] and seen.sees_agents[1, 0]


def test_vision_range_limits_sight():
    near, _, _ = scene((7.5, 0.5), EAST, vision_range=7.0)
    far, _, _ = scene((7.5, 0.5), EAST, vision_range=6.0)  # the hider is 6.32 m away
    assert near.sees_agents[1, 0] and not far.sees_agents[1, 0]


def test_boxes_are_seen_in_the_cone_and_hidden_by_walls():
    env, obs, _ = scene((7.5, 0.5), EAST, (3.0, 2.5))
    # The seeker sees it; the hider (facing west, box in its cone) does not: the wall cell's corner is in the way.
    assert env.sees_boxes.tolist() == [[False], [True]]
    box_slot = obs["seeker_0"][17:26]
    assert box_slot[0] == 1.0 and box_slot[1] == pytest.approx(0.15)
    behind, obs, _ = scene((7.5, 0.5), EAST, (6.5, 2.5))  # right behind the wall cell
    assert not behind.sees_boxes[1, 0]
    assert obs["seeker_0"][17:26].tolist() == [0.0] * 9


def pymunk_first_hit(space, start, end, ignore):
    hits = [h for h in space.segment_query(start, end, 0.0, pymunk.ShapeFilter()) if h.shape not in ignore]
    return min((h.alpha for h in hits), default=1.0)


@pytest.mark.parametrize("layout", ["quadrant", "rooms"])
def test_batched_rays_and_sight_lines_match_pymunk_segment_queries(layout):
    env = hide_and_seek_v0.parallel_env(layout=layout, prep_fraction=0.0, max_cycles=200)
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    arena, cfg = env.arena, env.config
    agent_shapes = arena.shapes
    box_shapes = [next(iter(b.shapes)) for b in arena.box_bodies]
    checked_rays = checked_lines = 0
    for step in range(40):
        env.step({a: rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents})
        if step % 8:
            continue
        pos, heads = env.agent_positions, env.agent_headings
        rays = env.rays
        for i in range(len(pos)):
            for k in range(cfg.n_rays):
                a = heads[i] + 2 * math.pi * k / cfg.n_rays
                end = pos[i] + cfg.ray_range * np.array([math.cos(a), -math.sin(a)])
                alpha = pymunk_first_hit(arena.space, tuple(pos[i]), tuple(end), {agent_shapes[i]})
                assert rays[i, k] == pytest.approx(alpha * cfg.ray_range, abs=1e-6)
                checked_rays += 1
            for j in range(len(pos)):
                if i == j:
                    continue
                alpha = pymunk_first_hit(arena.space, tuple(pos[i]), tuple(pos[j]), set(agent_shapes))
                delta = pos[j] - pos[i]
                ahead = np.array([math.cos(heads[i]), -math.sin(heads[i])]) @ delta / np.linalg.norm(delta)
                expected = alpha >= 1.0 - 1e-9 and ahead >= math.cos(cfg.vision_half_angle)
                assert env.sees_agents[i, j] == expected
                checked_lines += 1
            for b, shape in enumerate(box_shapes):
                alpha = pymunk_first_hit(arena.space, tuple(pos[i]), tuple(env.box_positions[b]), set(agent_shapes) | {shape})
                delta = env.box_positions[b] - pos[i]
                ahead = np.array([math.cos(heads[i]), -math.sin(heads[i])]) @ delta / np.linalg.norm(delta)
                expected = alpha >= 1.0 - 1e-9 and ahead >= math.cos(cfg.vision_half_angle)
                assert env.sees_boxes[i, b] == expected
    assert checked_rays == 5 * 4 * cfg.n_rays and checked_lines == 5 * 12


# --- who is seen, and what it pays (hide_and_seek_v1) ----------------------------------------------


# quadrant (12 x 12): the hiders' room is the top left (walls along column 5 and row 5, one door each)


def duel(seeker_heading: float, prep_fraction: float = 0.25, max_cycles: int = 8):
    """One hider and one seeker in the room, 3 m apart on a row, the hider facing the seeker."""
    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=0, prep_fraction=prep_fraction, max_cycles=max_cycles)
    obs, infos = env.reset(seed=0, options={
        "agent_positions": {"hider_0": (1.5, 1.5), "seeker_0": (4.5, 1.5)},
        "agent_headings": {"hider_0": 0.0, "seeker_0": seeker_heading},
    })
    return env, obs, infos


def test_preparation_pays_nothing_then_a_seen_hider_loses_a_point_a_step():
    env, _, infos = duel(math.pi)  # the seeker faces the hider
    expected_reset = {
        "team": 0, "preparation": True, "hider_seen": True, "hidden_fraction": 0.0, "chase_share": 0.0,
        "play_steps": 0, "box_movement_prep": 0.0, "grabs_hider": 0, "grabs_seeker": 0, "locks_hider": 0, "locks_seeker": 0,
        "unlocks_hider": 0, "unlocks_seeker": 0, "locked_boxes_hider": 0, "locked_boxes_seeker": 0, "fort": False,
        "fort_now": False, "team_return_hider": 0.0, "team_return_seeker": 0.0, "seen": True, "holding": -1,
        "out_of_play_area": False,
    }
    assert infos["hider_0"] == expected_reset
    assert infos["seeker_0"] == {**expected_reset, "team": 1}
    for step in range(2):  # two preparation steps (0.25 of 8): nothing is paid
        _, rewards, terms, truncs, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
        assert rewards == {"hider_0": 0.0, "seeker_0": 0.0} and infos["hider_0"]["preparation"] is True
        assert infos["hider_0"]["play_steps"] == 0
    for step in range(1, 3):
        _, rewards, terms, truncs, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
        assert rewards == {"hider_0": -1.0, "seeker_0": 1.0}
        assert infos["hider_0"]["preparation"] is False and infos["seeker_0"]["preparation"] is False
        assert infos["hider_0"]["play_steps"] == step and infos["seeker_0"]["play_steps"] == step
        assert infos["hider_0"]["hidden_fraction"] == 0.0 and infos["hider_0"]["chase_share"] == 1.0
        assert (infos["hider_0"]["team_return_hider"], infos["hider_0"]["team_return_seeker"]) == (-1.0 * step, 1.0 * step)
        assert infos["hider_0"]["seen"] is True and infos["seeker_0"]["seen"] is True  # seen / sees a hider
        assert terms == {"hider_0": False, "seeker_0": False} and truncs == {"hider_0": False, "seeker_0": False}


def test_an_unseen_hider_gains_a_point_a_step():
    env, _, infos = duel(0.0, prep_fraction=0.0)  # the seeker looks east, away from the hider
    assert infos["hider_0"]["hider_seen"] is False and infos["hider_0"]["preparation"] is False
    for step in range(1, 4):
        _, rewards, _, _, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
        assert rewards == {"hider_0": 1.0, "seeker_0": -1.0}
        assert infos["hider_0"]["hidden_fraction"] == 1.0 and infos["hider_0"]["chase_share"] == 0.0
        assert (infos["seeker_0"]["team_return_hider"], infos["seeker_0"]["team_return_seeker"]) == (float(step), -float(step))
        assert infos["hider_0"]["seen"] is False and infos["seeker_0"]["seen"] is False


def test_seen_is_per_hider():
    env = hide_and_seek_v1.parallel_env(n_hiders=2, n_seekers=1, n_boxes=0, prep_fraction=0.0)
    _, infos = env.reset(seed=0, options={
        "agent_positions": {"hider_0": (1.5, 1.5), "hider_1": (10.5, 10.5), "seeker_0": (4.5, 1.5)},
        "agent_headings": {"seeker_0": math.pi, "hider_0": 0.0, "hider_1": 0.0}})
    assert {a: infos[a]["seen"] for a in env.agents} == {"hider_0": True, "hider_1": False, "seeker_0": True}


def test_use_compiled_is_the_senses_switch():
    env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=0)
    if not env.use_compiled:
        pytest.skip("numba is not installed: the compiled senses are off")
    env.use_compiled = False
    assert env.use_compiled is False and env._batch.senses.use_compiled is False
    env.use_compiled = True
    assert env._batch.senses.use_compiled is True
