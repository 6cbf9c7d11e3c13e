"""hide_and_seek_v1: thin walls and doors, the fort test, the lock rule, rigid locks and frozen seekers,
spawns and the curriculum, state(), the physics limits, and v0 left exactly as it was."""

import hashlib
import math

import numpy as np
import pytest

from envs import hide_and_seek_v0, hide_and_seek_v1
from envs.hide_and_seek import forts, layouts
from marl import floorplan
from marl.geometry import point_rectangle_distances

EAST, NORTH, WEST, SOUTH = 0.0, math.pi / 2, math.pi, -math.pi / 2
OPEN = ["........", "........", "........", "........", "........"]


def act(drive_x=1, drive_y=1, turn=1, grab=0, lock=0):
    return np.array([drive_x, drive_y, turn, grab, lock])


IDLE = act()


def placed(hider, seeker, boxes, headings=(EAST, WEST), angles=None, **kwargs):
    kwargs = {"prep_fraction": 0.0, "max_cycles": 200, "layout": OPEN, "n_hiders": 1, "n_seekers": 1, "n_boxes": len(boxes),
              "hider_spawn": "anywhere", "box_spawn": "plan", **kwargs}  # fmt: skip
    env = hide_and_seek_v1.parallel_env(**kwargs)
    options = {
        "agent_positions": {"hider_0": hider, "seeker_0": seeker},
        "agent_headings": {"hider_0": headings[0], "seeker_0": headings[1]},
    }
    if boxes:
        options.update(box_positions=boxes, box_angles=angles if angles is not None else [0.0] * len(boxes))
    env.reset(seed=0, options=options)
    return env


# --- walls and doors ------------------------------------------------------------------------


def test_thin_walls_leave_a_one_metre_door_and_join_at_the_corner():
    plan = layouts.resolve("quadrant")
    walls = floorplan.thin_wall_rectangles(plan, 0.3)
    # The room's east wall: x in [5.35, 5.65], broken at the door (row 2: y in [2, 3]); the south wall meets it.
    assert walls.tolist() == [[5.35, 0.0, 5.65, 2.0], [5.35, 3.0, 5.65, 5.65], [0.0, 5.35, 5.65, 5.65]]
    assert floorplan.thin_wall_rectangles(plan, 1.0).tolist() == plan.wall_rectangles.tolist()
    room = layouts.find_room(plan)
    assert len(room.cells) == 25 and [d.cell for d in room.doors] == [(2, 5)]
    a, b, normal = room.doors[0].opening(0.3)
    assert a.tolist() == [5.35, 2.0] and b.tolist() == [5.35, 3.0] and normal.tolist() == [-1.0, 0.0]


def test_an_agent_fits_through_the_door_and_not_through_the_wall():
    env = placed(hider=(4.5, 2.5), seeker=(11.0, 11.0), boxes=[], layout="quadrant", n_boxes=0)
    for _ in range(10):
        env.step({"hider_0": act(drive_x=2), "seeker_0": IDLE})
    assert env.agent_positions[0, 0] > 6.0  # out through the door
    env = placed(hider=(4.5, 0.5), seeker=(11.0, 11.0), boxes=[], layout="quadrant", n_boxes=0)
    for _ in range(10):
        env.step({"hider_0": act(drive_x=2), "seeker_0": IDLE})
    assert 5.35 - 0.3 - 0.02 < env.agent_positions[0, 0] < 5.35 - 0.3 + 0.02  # stopped by the wall's face


def test_random_doors_redraw_one_or_two_coverable_doors_per_seed():
    env = hide_and_seek_v1.parallel_env(random_doors=True)
    seen = set()
    for seed in range(12):
        env.reset(seed=seed)
        doors = tuple(d.cell for d in env.room.doors)
        assert 1 <= len(doors) <= 2 and len(env.room.cells) == 25
        seen.add(doors)
    assert len(seen) > 3


# --- the fort test ----------------------------------------------------------------------------

QUADRANT_DOOR = layouts.find_room(layouts.resolve("quadrant")).doors[0]
HALF = np.array([[0.75, 0.25]])


@pytest.mark.parametrize(
    "centre, angle, covered",
    [
        ((5.08, 2.5), math.pi / 2, True),  # a plank across the door, inside, against the wall
        ((5.92, 2.5), math.pi / 2, True),  # the same outside
        ((5.08, 2.1), math.pi / 2, False),  # slid along the wall: a gap at the south jamb
        ((4.99, 2.79), math.pi / 2 + 0.16, False),  # tilted, its north end off the jamb (a scripted builder's near miss)
        ((4.85, 2.5), math.pi / 2, False),  # 0.25 m off the wall
        ((5.05, 2.5), math.pi / 2, True),  # 5 cm off the wall
        # The test's tolerance, which a curriculum's nearest start must lie beyond (docs/benchmarks.md,
        # "After the fourth run"): 8 cm further out than the covering pose still covers, 10 cm does not
        # (the plan's walls alone; the env's test also counts the boundary walls, which stop a few of
        # the most slanted sight lines, so there 10 cm still covers and 11 cm does not).
        ((5.00, 2.5), math.pi / 2, True),
        ((4.98, 2.5), math.pi / 2, False),
        ((4.6, 2.5), 0.0, False),  # end-on to the door
        ((5.08, 2.5), math.pi / 2 + 0.4, False),  # turned: its ends leave the wall
    ],
)
def test_a_door_is_covered_only_by_a_box_lying_across_it(centre, angle, covered):
    walls = floorplan.thin_wall_rectangles(layouts.resolve("quadrant"), 0.3)
    assert forts.door_covered(QUADRANT_DOOR, 0.3, np.array([centre]), np.array([angle]), HALF, walls) is covered
    assert not forts.door_covered(QUADRANT_DOOR, 0.3, np.array([centre]), np.array([angle]), HALF)  # no walls: the plank's ends are open


def test_a_fort_needs_every_door_covered_by_a_hider_lock():
    room = layouts.find_room(layouts.resolve("quadrant"))
    walls = floorplan.thin_wall_rectangles(layouts.resolve("quadrant"), 0.3)
    centres, angles, half = np.array([[5.08, 2.5], [1.0, 1.0]]), np.array([math.pi / 2, 0.0]), np.repeat(HALF, 2, axis=0)
    assert forts.is_fort(room, 0.3, centres, angles, half, [True, False], walls)
    assert not forts.is_fort(room, 0.3, centres, angles, half, [False, True], walls)  # the door plank is not hider-locked
    assert not forts.is_fort(None, 0.3, centres, angles, half, [True, True], walls)


def test_the_env_reports_a_fort_at_the_end_of_preparation():
    pose, angle = forts.covering_pose(QUADRANT_DOOR, 0.3, (1.5, 0.5))
    env = hide_and_seek_v1.parallel_env(hider_spawn="room", max_cycles=20, prep_fraction=0.5)
    env.reset(seed=0, options={"agent_positions": {"hider_0": (4.4, 2.5)}, "agent_headings": {"hider_0": EAST},
                               "box_positions": [pose, (1.0, 4.5)], "box_angles": [angle, 0.0]})  # fmt: skip
    others = {a: IDLE for a in env.agents if a != "hider_0"}
    _, _, _, _, infos = env.step({"hider_0": act(lock=1), **others})
    assert env.box_locks[0] == "hider" and infos["hider_0"]["fort_now"] and not infos["hider_0"]["fort"]
    while env.agents:
        _, _, _, _, infos = env.step({"hider_0": IDLE, **others})
    assert infos["hider_0"]["fort"] and infos["seeker_0"]["fort"]


def test_the_fort_bonus_rewards_the_hiders_once_as_preparation_ends_and_only_for_a_fort():
    pose, angle = forts.covering_pose(QUADRANT_DOOR, 0.3, (1.5, 0.5))
    scene = {"agent_positions": {"hider_0": (4.4, 2.5)}, "agent_headings": {"hider_0": EAST},
             "box_positions": [pose, (1.0, 4.5)], "box_angles": [angle, 0.0]}  # fmt: skip
    for lock, expected in ((1, 2.5), (0, 0.0)):
        env = hide_and_seek_v1.parallel_env(hider_spawn="room", max_cycles=20, prep_fraction=0.5, fort_bonus=2.5)
        env.reset(seed=0, options=scene)
        others = {a: IDLE for a in env.agents if a != "hider_0"}
        prep_rewards = []
        for step in range(10):
            _, rewards, _, _, infos = env.step({"hider_0": act(lock=lock if step == 0 else 0), **others})
            prep_rewards.append([rewards[a] for a in env.possible_agents])
        assert infos["hider_0"]["preparation"] and infos["hider_0"]["fort"] == bool(lock)
        assert prep_rewards[:9] == [[0.0] * 4] * 9  # nothing before the last step of preparation
        assert prep_rewards[9] == [expected, expected, 0.0, 0.0]  # hiders only, once
        assert (infos["hider_0"]["team_return_hider"], infos["hider_0"]["team_return_seeker"]) == (expected, 0.0)
    env.fort_bonus = 0.0
    with pytest.raises(ValueError, match=r"fort_bonus: must lie in \[0.0, 1000.0\], got -1"):
        env.fort_bonus = -1
    with pytest.raises(ValueError, match=r"options\['fort_bonus'\]: must lie in \[0.0, 1000.0\]"):
        env.reset(seed=0, options={"fort_bonus": 1e9})


def test_door_shaping_pays_the_hiders_for_bringing_a_plank_to_the_door_and_sums_to_the_potentials_change():
    pose, angle = forts.covering_pose(QUADRANT_DOOR, 0.3, (1.5, 0.5))
    start = (pose[0] - 1.0, pose[1])  # the plank 1 m in front of the door, along the wall; a hider behind it pushes east
    scene = {"agent_positions": {"hider_0": (start[0] - 0.6, 2.5)}, "agent_headings": {"hider_0": EAST},
             "box_positions": [start, (1.0, 4.5)], "box_angles": [angle, 0.0]}  # fmt: skip
    env = hide_and_seek_v1.parallel_env(hider_spawn="room", max_cycles=20, prep_fraction=0.5, door_shaping=2.0)
    env.reset(seed=0, options=scene)
    before = forts.door_potential(env.room, 0.3, env.box_positions, env.box_angles, (1.5, 0.5))
    others = {a: IDLE for a in env.agents if a != "hider_0"}
    paid = []
    for _ in range(10):
        _, rewards, _, _, infos = env.step({"hider_0": act(drive_x=2), **others})
        paid.append(rewards["hider_0"])
        assert rewards["hider_0"] == rewards["hider_1"] and rewards["seeker_0"] == 0.0
    after = forts.door_potential(env.room, 0.3, env.box_positions, env.box_angles, (1.5, 0.5))
    assert before == pytest.approx(-1.0, abs=0.02) and after > -0.3  # pushed most of the way
    assert sum(paid) == pytest.approx(2.0 * (after - before)) and sum(paid) > 1.4
    assert infos["hider_0"]["team_return_hider"] == pytest.approx(sum(paid))
    _, rewards, *_ = env.step({"hider_0": act(drive_x=2), **others})
    assert rewards["hider_0"] in (-1.0, 1.0)  # play: no shaping


def test_room_shaping_pays_the_hiders_as_their_share_in_the_room_grows_and_only_in_preparation():
    """hider_0 walks west through the door while hider_1 waits inside: the share in the room goes
    0.5 -> 1.0 on the step hider_0 enters a room cell, which pays both hiders 3.0 x 0.5; play pays
    no shaping, and the team return counts it."""
    scene = {"agent_positions": {"hider_0": (6.5, 2.5), "hider_1": (1.5, 1.5)}, "agent_headings": {"hider_0": WEST},
             "box_positions": [(1.0, 4.3), (3.0, 4.3)], "box_angles": [0.0, 0.0]}  # fmt: skip
    env = hide_and_seek_v1.parallel_env(hider_spawn="room", max_cycles=20, prep_fraction=0.5, room_shaping=3.0)
    env.reset(seed=0, options=scene)
    paid = []
    for _ in range(10):
        _, rewards, _, _, infos = env.step({**{a: IDLE for a in env.agents}, "hider_0": act(drive_x=0)})
        paid.append(rewards["hider_0"])
        assert rewards["hider_0"] == rewards["hider_1"] and rewards["seeker_0"] == 0.0
    assert env.room.contains(env.agent_positions[:2]).all()
    assert sorted(paid) == [0.0] * 9 + [1.5] and infos["hider_0"]["team_return_hider"] == 1.5
    _, rewards, *_ = env.step({a: IDLE for a in env.agents})
    assert rewards["hider_0"] in (-1.0, 1.0)  # play: no shaping
    with pytest.raises(ValueError, match="room_shaping"):
        env.room_shaping = -1.0


# --- locks ---------------------------------------------------------------------------------------


def test_lock_never_undoes_and_unlock_needs_five_steps_held():
    env = placed(hider=(3.5, 2.5), seeker=(7.5, 0.5), boxes=[(4.3, 2.5)], angles=[math.pi / 2])
    env.step({"hider_0": act(lock=1), "seeker_0": IDLE})
    assert env.box_locks == ["hider"]
    for _ in range(6):  # holding or pressing lock again changes nothing
        env.step({"hider_0": act(lock=1), "seeker_0": IDLE})
        env.step({"hider_0": act(lock=0), "seeker_0": IDLE})
    assert env.box_locks == ["hider"]
    for _ in range(4):
        env.step({"hider_0": act(lock=2), "seeker_0": IDLE})
    env.step({"hider_0": act(lock=0), "seeker_0": IDLE})  # a break restarts the count
    for _ in range(4):
        env.step({"hider_0": act(lock=2), "seeker_0": IDLE})
    assert env.box_locks == ["hider"]
    _, _, _, _, infos = env.step({"hider_0": act(lock=2), "seeker_0": IDLE})
    assert env.box_locks == [None] and (infos["hider_0"]["unlocks_hider"], infos["hider_0"]["unlocks_seeker"]) == (1, 0)


def test_seekers_cannot_unlock_a_hider_lock_however_long_they_hold():
    env = placed(hider=(3.5, 2.5), seeker=(4.9, 2.5), boxes=[(4.3, 2.5)], angles=[math.pi / 2])
    env.step({"hider_0": act(lock=1), "seeker_0": IDLE})
    for _ in range(12):
        env.step({"hider_0": IDLE, "seeker_0": act(lock=2)})
    assert env.box_locks == ["hider"]


def test_a_locked_box_does_not_move_or_turn_at_all_under_pushing():
    env = placed(hider=(3.5, 2.5), seeker=(5.0, 2.0), boxes=[(4.3, 2.5)], angles=[math.pi / 2])
    env.step({"hider_0": act(lock=1), "seeker_0": IDLE})
    where, angle = env.box_positions.copy(), env.box_angles.copy()
    for step in range(30):  # both push from both sides, the seeker off-centre to turn it
        env.step({"hider_0": act(drive_x=2, drive_y=0 if step % 2 else 2), "seeker_0": act(drive_x=0, drive_y=2)})
    assert env.box_positions.tolist() == where.tolist() and env.box_angles.tolist() == angle.tolist()


def test_a_box_sunk_in_a_wall_cannot_be_locked_until_it_is_clear():
    env = placed(hider=(3.0, 0.5), seeker=(7.5, 4.5), boxes=[(4.0, 0.2)], angles=[0.0])  # 5 cm into the top boundary
    depth = env.arena.box_wall_overlap(0)
    env.step({"hider_0": act(turn=1, lock=1), "seeker_0": IDLE})
    assert depth > 0.01 and (env.box_locks == [None] or env.arena.box_wall_overlap(0) <= 0.01)


@pytest.mark.parametrize("version, extra", [(hide_and_seek_v1, {"hider_spawn": "room"}), (hide_and_seek_v0, {})])
def test_the_seeded_lock_contest_of_issue_12_leaves_every_locked_box_still(version, extra):
    """The issue's repro (quadrant, 2 v 3, 4 boxes, prep 0.2, 47 steps, seed 1913822703): v1 and v0, default locks."""
    env = version.parallel_env(n_hiders=2, n_seekers=3, n_boxes=4, prep_fraction=0.2, max_cycles=47, **extra)
    for seed in (1913822703, 1, 2):
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        locked_at: dict = {}
        checked = 0
        while env.agents:
            lock_values = env.action_space(env.agents[0]).nvec[-1]  # v1: none / lock / unlock; v0: none / toggle
            actions = {a: np.array([*rng.integers(0, 3, 3), 1, rng.integers(0, lock_values)]) for a in env.agents}  # grab, lock hard
            env.step(actions)
            for box, team in enumerate(env.box_locks):
                state = (env.box_positions[box].tolist(), float(env.box_angles[box]))
                if team is None:
                    locked_at.pop(box, None)
                elif box in locked_at:
                    assert state == locked_at[box], f"seed {seed}: locked box {box} moved"
                    checked += 1
                else:
                    locked_at[box] = state
        assert checked > 20, f"seed {seed}: the contest locked too little to test anything ({checked} locked box-steps)"


@pytest.mark.parametrize("version", [hide_and_seek_v1, hide_and_seek_v0])
def test_frozen_seekers_are_not_shoved_during_preparation(version):
    env = version.parallel_env(layout="rooms", n_hiders=3, n_seekers=2, n_boxes=0, prep_fraction=0.5, max_cycles=40)
    for seed in range(3):
        env.reset(seed=seed)
        seeker = env.agent_positions[3].copy()
        # Every hider drives into seeker_0 for the whole preparation phase.
        for _ in range(env.prep_steps):
            pos = env.agent_positions
            actions = {a: IDLE for a in env.agents}
            for h in range(3):
                dx, dy = seeker - pos[h]
                actions[f"hider_{h}"] = act(drive_x=1 + int(np.sign(dx)), drive_y=1 + int(np.sign(dy)))
            env.step(actions)
            assert env.agent_positions[3].tolist() == seeker.tolist()


# --- observations and state -------------------------------------------------------------------------


def test_own_observation_fields_of_a_hand_placed_scene():
    env = placed(hider=(2.0, 1.0), seeker=(7.0, 4.0), boxes=[(3.2, 1.0)], headings=(NORTH, WEST), angles=[math.pi / 2])
    layout = env.observation_layout
    env.step({"hider_0": act(drive_x=2, grab=1, lock=1), "seeker_0": IDLE})  # east, grabbing and locking
    obs, *_ = env.step({"hider_0": act(drive_x=2, lock=1), "seeker_0": IDLE})
    own = obs["hider_0"]
    x, y = env.agent_positions[0]
    vx, vy = env.arena.bodies[0].velocity
    assert own[layout.slice("position")] == pytest.approx([x / 8, y / 5], abs=1e-6)
    assert own[layout.slice("velocity")] == pytest.approx([vx / 2.5, vy / 2.5], abs=1e-6)
    assert own[layout.slice("heading")] == pytest.approx([0.0, 1.0], abs=1e-6)  # north: (cos, sin) = (0, 1)
    assert own[layout.slice("holding")] == [0.0]  # the box got locked, which let go of it
    assert own[layout.slice("lock_pressed")] == [1.0]
    assert own[layout.slice("team")] == [1.0] and obs["seeker_0"][layout.slice("team")] == [0.0]
    assert x > 2.0 and y == pytest.approx(1.0, abs=1e-3)  # x, not y, moved: the fields are not swapped


def test_state_is_the_unmasked_scene():
    env = placed(hider=(2.0, 1.0), seeker=(7.0, 4.0), boxes=[(3.2, 3.0)], headings=(WEST, EAST), angles=[math.pi / 2])
    state = env.state()
    assert env.state_space.contains(state) and state.shape == (2 + 8 * 2 + 8,)
    # Nobody sees anybody (the seeker faces away), yet the state holds every position.
    assert not env.sees_agents.any()
    assert state[2:10].tolist() == pytest.approx([1, 2 / 8, 1 / 5, 0, 0, -1, 0, 0], abs=1e-6)
    assert state[10:18].tolist() == pytest.approx([0, 7 / 8, 4 / 5, 0, 0, 1, 0, 0], abs=1e-6)
    assert state[18:20].tolist() == pytest.approx([3.2 / 8, 3.0 / 5], abs=1e-6)
    assert state[22:24].tolist() == pytest.approx([-1.0, 0.0], abs=1e-6)  # cos 2b, sin 2b of a quarter turn


def test_properties_before_reset_say_what_to_call():
    env = hide_and_seek_v1.parallel_env()
    for name in ("agent_positions", "box_locks", "holding", "sees_agents", "box_positions", "fort_now"):
        with pytest.raises(RuntimeError, match=rf"^{name} called before reset\(\) \(or after close\(\)\); call reset\(\) first$"):
            getattr(env, name)


# --- spawns and the curriculum --------------------------------------------------------------------


def test_boxes_spawn_in_the_room_and_hiders_anywhere():
    env = hide_and_seek_v1.parallel_env()
    outside = 0
    for seed in range(10):
        env.reset(seed=seed)
        assert env.room.contains(env.box_positions).all()
        outside += int((~env.room.contains(env.agent_positions[:2])).sum())
    assert outside > 0  # hiders are not confined to the room


def test_boxes_spawn_in_the_room_even_when_hiders_spawn_on_the_plan():
    for seed in range(5):
        env = hide_and_seek_v1.parallel_env(n_hiders=1, n_seekers=1, n_boxes=2, hider_spawn="plan", box_spawn="room")
        env.reset(seed=seed)
        cells = {(int(y), int(x)) for x, y in env.box_positions.tolist()}
        assert cells <= env.room.cells, seed


def test_the_curriculum_knob_starts_a_box_across_the_door_and_is_settable_between_episodes():
    env = hide_and_seek_v1.parallel_env()
    env.box_at_door_probability = 1.0
    env.reset(seed=3)
    pose, angle = forts.covering_pose(env.room.doors[0], 0.3, (1.5, 0.5))
    assert env.box_positions[0].tolist() == pytest.approx(pose.tolist()) and env.box_angles[0] == pytest.approx(angle)
    env.reset(seed=3, options={"box_at_door_probability": 0.0})
    assert not np.allclose(env.box_positions[0], pose)
    with pytest.raises(ValueError, match=r"box_at_door_probability: must lie in \[0.0, 1.0\]"):
        env.box_at_door_probability = 1.5


def test_the_door_distance_knob_starts_the_plank_in_front_of_the_door_within_the_distance():
    env = hide_and_seek_v1.parallel_env(box_at_door_probability=1.0)
    pose, angle = forts.covering_pose(env.room.doors[0], 0.3, (1.5, 0.5))
    across = []
    for seed in range(5):
        env.reset(seed=seed)
        across.append(env.box_positions.tolist())
    env.box_door_distance = 2.0
    shifts = []
    for seed in range(30):
        env.reset(seed=seed)
        offset = pose - env.box_positions[0]
        assert offset[1] == pytest.approx(0.0, abs=1e-12) and env.box_angles[0] == pytest.approx(angle)  # straight into the room
        assert env.room.contains(env.box_positions).all()
        shifts.append(offset[0])
    assert 0.0 <= min(shifts) < 0.5 and 1.5 < max(shifts) <= 2.0  # spread over [0, 2] m, the door's normal is -x
    env.reset(seed=0, options={"box_door_distance": 0.0})  # back to 0: across the door, the same draws as before
    assert env.box_positions.tolist() == across[0]
    env.reset(seed=0, options={"box_door_distance": 0.5, "box_door_min_distance": 0.3})
    shifts = []
    for seed in range(20):
        env.reset(seed=seed)
        shifts.append(pose[0] - env.box_positions[0][0])
    assert 0.3 <= min(shifts) < 0.35 and 0.45 < max(shifts) <= 0.5  # never closer than the least distance
    with pytest.raises(ValueError, match=r"box_door_distance: must lie in \[0.0, 100.0\], got -0.5"):
        env.box_door_distance = -0.5


def test_the_room_knob_starts_the_hiders_inside_and_at_zero_replays_the_default_episodes():
    default, knob = hide_and_seek_v1.parallel_env(), hide_and_seek_v1.parallel_env(hider_room_probability=0.0)
    inside = hide_and_seek_v1.parallel_env()
    for seed in range(10):
        default.reset(seed=seed)
        knob.reset(seed=seed)
        assert knob.agent_positions.tolist() == default.agent_positions.tolist()  # no extra draw at 0
        inside.reset(seed=seed, options={"hider_room_probability": 1.0})
        assert inside.room.contains(inside.agent_positions[:2]).all()
    half = hide_and_seek_v1.parallel_env(hider_room_probability=0.5)
    starts = []
    for seed in range(40):
        half.reset(seed=seed)
        starts.append(bool(half.room.contains(half.agent_positions[:2]).all()))
    assert 10 <= sum(starts) <= 35  # both kinds of start occur (some 'anywhere' starts fall inside too)
    with pytest.raises(ValueError, match=r"hider_room_probability: must lie in \[0.0, 1.0\]"):
        inside.hider_room_probability = -0.1
    with pytest.raises(ValueError, match=r"hider_room_probability: needs box_spawn='room'"):
        hide_and_seek_v1.parallel_env(box_spawn="plan", hider_room_probability=0.5)


def test_reward_knobs_leave_the_starts_alone_and_every_spawn_knob_moves_them():
    """SPAWN_KNOBS (what the emergence report replays as "the curriculum's end") are exactly the
    knobs that change where things start; the reward knobs do not."""
    from envs.hide_and_seek.config import KNOB_RANGES, REWARD_KNOBS, SPAWN_KNOBS

    assert sorted(SPAWN_KNOBS + REWARD_KNOBS) == sorted(KNOB_RANGES)

    def starts(**knobs):
        env = hide_and_seek_v1.parallel_env(**{"box_at_door_probability": 1.0, "box_door_distance": 2.0, **knobs})
        out = []
        for seed in range(6):
            env.reset(seed=seed)
            out.append((env.agent_positions.round(6).tolist(), env.box_positions.round(6).tolist()))
        return out

    base = starts()
    assert starts(fort_bonus=30.0, door_shaping=20.0) == base
    moved = {"box_at_door_probability": 0.0, "hider_room_probability": 1.0, "box_door_distance": 3.0,
             "box_door_min_distance": 1.0, "hider_behind_box_probability": 1.0}  # fmt: skip
    assert sorted(moved) == sorted(SPAWN_KNOBS)
    for knob, value in moved.items():
        assert starts(**{knob: value}) != base, knob


def test_the_behind_knob_starts_a_hider_one_push_from_a_fort_and_at_zero_or_with_no_door_box_draws_nothing():
    near_door = {"box_at_door_probability": 1.0, "hider_room_probability": 1.0, "box_door_distance": 0.2, "box_door_min_distance": 0.12}
    behind = hide_and_seek_v1.parallel_env(**near_door, hider_behind_box_probability=1.0)
    forts_after_a_push, forts_idle = [], []
    for seed in range(8):
        behind.reset(seed=seed)
        hider, plank = behind.agent_positions[0], behind.box_positions[0]
        # On the room side of the plank (the door's normal is -x here), 0.05 m from its face, facing the door.
        assert hider.tolist() == pytest.approx([plank[0] - (0.25 + 0.3 + 0.05), plank[1]]) and behind.agent_headings[0] == EAST
        assert np.hypot(*(behind.agent_positions[1:] - hider).T).min() >= 0.65  # the other agents keep clear of it
        gap = point_rectangle_distances(hider[None], behind.box_positions[1:], behind.box_angles[1:], np.array([[0.75, 0.25]]))
        assert gap.min() >= 0.35  # and so does the other plank
        for pushes, out in ((6, forts_after_a_push), (0, forts_idle)):
            behind.reset(seed=seed)
            for t in range(32):  # the preparation phase: push east, then hold the lock
                actions = {agent: IDLE for agent in behind.agents}
                actions["hider_0"] = act(drive_x=2) if t < pushes else act(lock=1) if t < pushes + 4 else IDLE
                infos = behind.step(actions)[-1]
            out.append(infos["hider_0"]["fort"])
    assert all(forts_after_a_push) and not any(forts_idle)  # a push from 0.12-0.2 m makes it, locking where it lies does not

    plain, zero = hide_and_seek_v1.parallel_env(**near_door), hide_and_seek_v1.parallel_env(**near_door, hider_behind_box_probability=0.0)
    no_door_box = hide_and_seek_v1.parallel_env(hider_behind_box_probability=1.0)
    for seed in range(5):
        plain.reset(seed=seed)
        zero.reset(seed=seed)
        no_door_box.reset(seed=seed)
        default = hide_and_seek_v1.parallel_env()
        default.reset(seed=seed)
        assert zero.agent_positions.tolist() == plain.agent_positions.tolist() and zero.box_positions.tolist() == plain.box_positions.tolist()
        assert no_door_box.agent_positions.tolist() == default.agent_positions.tolist()  # no door-start box: no draw
    half = hide_and_seek_v1.parallel_env(**near_door, hider_behind_box_probability=0.5)
    starts = []
    for seed in range(40):
        half.reset(seed=seed)
        starts.append(bool(np.hypot(*(half.agent_positions[0] - half.box_positions[0])) < 0.61))
    assert 10 <= sum(starts) <= 30
    with pytest.raises(ValueError, match=r"hider_behind_box_probability: must lie in \[0.0, 1.0\], got 2"):
        behind.hider_behind_box_probability = 2
    with pytest.raises(ValueError, match=r"hider_behind_box_probability: needs box_spawn='room'"):
        hide_and_seek_v1.parallel_env(box_spawn="plan", hider_behind_box_probability=0.5)


# --- configuration ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"dt": 0.08}, r"dt, max_speed: a body may travel max_speed \* dt = 0.2 m in one substep"),
        ({"max_speed": 1e6}, r"dt, max_speed: a body may travel"),
        ({"drive_force": 1e6}, r"drive_force, agent_mass, box_mass: the drive can change"),
        ({"agent_mass": 1e-6}, r"drive_force, agent_mass, box_mass"),
        ({"wall_thickness": 0.01}, r"wall_thickness: must lie in"),
        ({"box_shape": (1.5,)}, r"box_shape: must be None or \(length, width\)"),
        ({"hider_spawn": "attic"}, r"hider_spawn: must be one of \['plan', 'room', 'anywhere'\]"),
        ({"lock_rule": "sticky"}, r"lock_rule: must be one of"),
        ({"grab_joint": "glue"}, r"grab_joint: must be one of \['pivot', 'weld'\], got 'glue'"),
        ({"grab_torque": -1.0}, r"grab_torque: must lie in"),
        ({"layout": OPEN, "n_hiders": 1, "n_seekers": 1}, r"'room' spawns and random doors need a plan"),
    ],
)
def test_bad_v1_config_raises_a_clear_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        hide_and_seek_v1.parallel_env(**kwargs)


def test_numpy_numbers_are_accepted():
    env = hide_and_seek_v1.parallel_env(prep_fraction=np.float32(0.4), max_cycles=np.int64(50))
    assert env.prep_steps == 20


def test_v0_replays_its_trajectories_bit_for_bit():
    """The hash of 120 random steps on v0's quadrant, recorded on main before v1 existed
    (``rigid_locks=False``: the first release's joint-held locks, now off by default)."""
    digest = hashlib.sha256()
    env = hide_and_seek_v0.parallel_env(max_cycles=120, prep_fraction=0.25, rigid_locks=False)
    for seed in range(2):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        while env.agents:
            obs, rewards, *_ = env.step({a: rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents})
            for a in sorted(obs):
                digest.update(obs[a].tobytes())
                digest.update(np.float64(rewards[a]).tobytes())
    assert digest.hexdigest() == V0_DIGEST


V0_DIGEST = "25f3b0575dc53a097a53b42cd9005a25fbcd7fe31b065a9ef808f63db7a34dd4"


# --- frames a person can read -----------------------------------------------------------------------


def test_frames_draw_seeker_sight_lines_to_seen_hiders_only_a_seen_ring_thin_walls_and_a_phase_bar():
    from envs.hide_and_seek import drawing
    from marl import render as rendering

    env = hide_and_seek_v1.parallel_env(layout=["........"] * 4, hider_spawn="anywhere", box_spawn="plan", n_boxes=0,
                                        prep_fraction=0.5, max_cycles=4, render_mode="rgb_array")  # fmt: skip
    env.reset(seed=0, options={
        "agent_positions": {"hider_0": (1.0, 1.0), "hider_1": (7.0, 3.9), "seeker_0": (7.0, 1.0), "seeker_1": (7.0, 3.0)},
        # seeker_0 sees hider_0 along y = 1; hider_1 sees hider_0 (a teammate: no line); no seeker sees hider_1.
        "agent_headings": {"hider_0": SOUTH, "hider_1": WEST, "seeker_0": WEST, "seeker_1": EAST},
    })  # fmt: skip
    env.step({a: IDLE for a in env.agents})
    assert env.sees_agents[2, 0] and env.sees_agents[1, 0] and not env.sees_agents[2:, 1].any()
    frame = env.render()
    s = rendering.DEFAULT_SCALE

    def pixel(x, y):
        return tuple(int(v) for v in frame[int(y * s), int(x * s)])

    assert pixel(4.0, 1.0) == drawing.SEEKER_RGB  # the seeker's sight line to the hider it sees
    assert pixel(4.0, 2.45) not in (drawing.HIDER_RGB, drawing.SEEKER_RGB)  # no line between the two hiders
    ring = pixel(1.0 + 0.3 + 3 / s, 1.0)
    assert ring == drawing.SEEN_RGB  # the seen hider's ring
    assert pixel(7.0 + 0.3 + 3 / s, 3.9) != drawing.SEEN_RGB  # the unseen hider has none
    # One of four steps taken, in preparation (two of four): the bar is grey over its first quarter, 8 px high.
    assert tuple(frame[drawing.BAR_PX - 1, 3]) == drawing.PREP_RGB and tuple(frame[drawing.BAR_PX + 1, 3]) != drawing.PREP_RGB
    quadrant = hide_and_seek_v1.parallel_env(render_mode="rgb_array")
    quadrant.reset(seed=0)
    image = quadrant.render()
    assert tuple(image[int(1.0 * s), int(5.5 * s)]) == rendering.WALL_RGB  # the thin east wall of the room
    assert tuple(image[int(1.0 * s), int(5.8 * s)]) != rendering.WALL_RGB  # and floor just beyond it


def test_the_batched_vector_env_takes_the_curriculum_between_episodes():
    from policies.hide_and_seek.selfplay import base_envs

    vec = hide_and_seek_v1.vector_env(num_envs=2, max_cycles=5)
    vec.set_options({"box_at_door_probability": 1.0})
    vec.reset(seed=0)
    pose, angle = forts.covering_pose(QUADRANT_DOOR, 0.3, (1.5, 0.5))
    assert all(env.box_positions[0].tolist() == pytest.approx(pose.tolist()) for env in vec.envs)
    assert [env.box_at_door_probability for env in base_envs(vec)] == [1.0, 1.0]
