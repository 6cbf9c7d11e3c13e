"""Behaviour of hide_and_seek_v1 that the mutation benchmark (benchmarks/tools/mutation.py) found unpinned:
rewards and infos through preparation and play, turning and diagonal drives, options and actions
refused with their messages."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.hide_and_seek.hide_and_seek import parallel_env

IDLE = np.array([1, 1, 1, 0, 0])

# quadrant (12 x 12): the hiders' room is the top left (walls along column 5 and row 5, one door each)


def duel(seeker_heading: float, prep_fraction: float = 0.25, max_cycles: int = 8):
    """One hider and one seeker in the room, 3 m apart on a row, the hider facing the seeker."""
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=0, prep_fraction=prep_fraction, max_cycles=max_cycles)
    obs, infos = env.reset(seed=0, options={
        "agent_positions": {"hider_0": (1.5, 1.5), "seeker_0": (4.5, 1.5)},
        "agent_headings": {"hider_0": 0.0, "seeker_0": seeker_heading},
    })
    return env, obs, infos


def test_preparation_pays_nothing_then_a_seen_hider_loses_a_point_a_step():
    env, _, infos = duel(math.pi)  # the seeker faces the hider
    expected_reset = {
        "team": "hider", "preparation": True, "hider_seen": True, "hidden_fraction": 0.0, "chase_share": 0.0,
        "play_steps": 0, "box_movement_prep": 0.0, "grabs": {"hider": 0, "seeker": 0}, "locks": {"hider": 0, "seeker": 0},
        "unlocks": {"hider": 0, "seeker": 0}, "locked_boxes": {"hider": 0, "seeker": 0}, "fort": False, "fort_now": False,
        "team_return": {"hider": 0.0, "seeker": 0.0}, "seen": True, "holding": -1, "out_of_play_area": False,
    }
    assert infos["hider_0"] == expected_reset
    assert infos["seeker_0"] == {**expected_reset, "team": "seeker"}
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
        assert infos["hider_0"]["team_return"] == {"hider": -1.0 * step, "seeker": 1.0 * step}
        assert infos["hider_0"]["seen"] is True and infos["seeker_0"]["seen"] is True  # seen / sees a hider
        assert terms == {"hider_0": False, "seeker_0": False} and truncs == {"hider_0": False, "seeker_0": False}


def test_an_unseen_hider_gains_a_point_a_step():
    env, _, infos = duel(0.0, prep_fraction=0.0)  # the seeker looks east, away from the hider
    assert infos["hider_0"]["hider_seen"] is False and infos["hider_0"]["preparation"] is False
    for step in range(1, 4):
        _, rewards, _, _, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
        assert rewards == {"hider_0": 1.0, "seeker_0": -1.0}
        assert infos["hider_0"]["hidden_fraction"] == 1.0 and infos["hider_0"]["chase_share"] == 0.0
        assert infos["seeker_0"]["team_return"] == {"hider": float(step), "seeker": -float(step)}
        assert infos["hider_0"]["seen"] is False and infos["seeker_0"]["seen"] is False


def test_turning_and_a_diagonal_drive_read_back_in_the_observation():
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=0, prep_fraction=0.0, max_cycles=20)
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


@pytest.mark.parametrize("options, message", [
    ("x", "options: must be None or a dict, got 'x'"),
    ({"agent_positions": 3}, "options['agent_positions']: must be a dict from agent name to a value, got 3"),
    ({"agent_headings": [0.0]}, "options['agent_headings']: must be a dict from agent name to a value, got [0.0]"),
    ({"agent_positions": {"nobody": (1, 1)}}, "options['agent_positions']: unknown agent 'nobody'; agents are ['hider_0', 'seeker_0']"),
    ({"agent_headings": {"nobody": 1.0}}, "options['agent_headings']: unknown agent 'nobody'; agents are ['hider_0', 'seeker_0']"),
    ({"agent_positions": {"hider_0": (1, np.nan)}}, "options['agent_positions']['hider_0']: must be a finite (x, y) pair, got (1, nan)"),
    ({"agent_headings": {"hider_0": "a"}}, "options['agent_headings']['hider_0']: must be a finite number, got 'a'"),
    ({"box_positions": [[1, 2, 3]]}, "options['box_positions']: must be finite numbers of shape (1, 2), got [[1, 2, 3]]"),
    ({"box_angles": [1, 2]}, "options['box_angles']: must be finite numbers of shape (1,), got [1, 2]"),
    ({"box_at_door_probability": 2}, "options['box_at_door_probability']: must lie in [0.0, 1.0], got 2"),
])
def test_bad_options_are_named(options, message):
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=1)
    with pytest.raises(ValueError) as error:
        env.reset(seed=0, options=options)
    assert str(error.value) == message


def test_options_place_agents_and_boxes_and_set_the_curriculum():
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=1)
    env.reset(seed=0, options={"agent_positions": {"seeker_0": (8.5, 9.5)}, "agent_headings": {"seeker_0": 1.0},
                               "box_positions": [[9.0, 3.0]], "box_angles": [0.5], "box_at_door_probability": 0.75,
                               "unknown key": "ignored"})
    np.testing.assert_allclose(env._positions[1], [8.5, 9.5], atol=1e-9)
    np.testing.assert_allclose(env._headings[1], 1.0)
    np.testing.assert_allclose(env._box_pos[0], [9.0, 3.0], atol=1e-9)
    np.testing.assert_allclose(env._box_angle[0], 0.5, atol=1e-9)
    assert env.box_at_door_probability == 0.75
    env.box_at_door_probability = 0.25
    assert env.box_at_door_probability == 0.25 and type(env.box_at_door_probability) is float
    with pytest.raises(ValueError) as error:
        env.box_at_door_probability = 1.5
    assert str(error.value) == "box_at_door_probability: must lie in [0.0, 1.0], got 1.5"


@pytest.mark.parametrize("action", [[1, 1, 1, 0, 3], "a", [1, 1, 1, 0], [1, 1, 1, 2, 0]])
def test_bad_actions_are_named(action):
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=0)
    env.reset(seed=0)
    with pytest.raises(ValueError) as error:
        env.step({"hider_0": action, "seeker_0": IDLE})
    assert str(error.value) == (f"actions['hider_0']: must be 5 integers in MultiDiscrete([3, 3, 3, 2, 3]) "
                                f"(drive x, drive y, turn, grab, lock), got {action!r}")


def test_a_list_action_and_an_array_action_do_the_same():
    rows = []
    for make in (list, np.array):
        env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=0, prep_fraction=0.0)
        env.reset(seed=3)
        obs, *_ = env.step({"hider_0": make([2, 0, 2, 0, 0]), "seeker_0": make([0, 2, 0, 0, 0])})
        rows.append(np.concatenate([obs["hider_0"], obs["seeker_0"]]))
    np.testing.assert_array_equal(rows[0], rows[1])


def test_state_and_fort_need_a_reset_and_the_versions_and_wrappers():
    from envs.hide_and_seek.hide_and_seek import env as aec_env
    from envs.hide_and_seek.hide_and_seek import env_v0, parallel_env_v0, vector_env, vector_env_v0

    fresh = parallel_env()
    for read in (lambda: fresh.state(), lambda: fresh.fort_now):
        with pytest.raises(RuntimeError, match=r"called before reset\(\) \(or after close\(\)\); call reset\(\) first$"):
            read()
    assert parallel_env().metadata["name"] == "hide_and_seek_v1"
    assert parallel_env_v0().metadata["name"] == "hide_and_seek_v0"
    for make in (vector_env, vector_env_v0):
        vec = make()
        assert vec.num_envs == 16 * 4  # 16 arenas of 2 hiders and 2 seekers by default
        vec.close()
    for make, name in ((aec_env, "hide_and_seek_v1"), (env_v0, "hide_and_seek_v0")):
        aec = make(n_hiders=1, n_seekers=1, n_boxes=0)
        aec.reset(seed=0)
        assert aec.possible_agents == ["hider_0", "seeker_0"] and aec.metadata["name"] == name
    small = vector_env(num_envs=2, n_hiders=1, n_seekers=1, n_boxes=0)
    assert small.num_envs == 4
    small.close()


def test_use_compiled_is_the_senses_switch():
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=0)
    if not env.use_compiled:
        pytest.skip("numba is not installed: the compiled senses are off")
    env.use_compiled = False
    assert env.use_compiled is False and env._senses.use_compiled is False
    env.use_compiled = True
    assert env._senses.use_compiled is True


def plank_scene():
    """A hider 2 m from the top left corners, facing east, a plank 1.2 m ahead of it (within reach, in sight)."""
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.5, max_cycles=10)
    env.reset(seed=0, options={"agent_positions": {"hider_0": (2.0, 2.0), "seeker_0": (10.0, 10.0)},
                               "agent_headings": {"hider_0": 0.0, "seeker_0": 0.0},
                               "box_positions": [[3.2, 2.0]], "box_angles": [0.0]})
    return env


def test_holding_a_box_is_one_grab_and_locking_it_shows_in_infos_and_state():
    env = plank_scene()
    for _ in range(3):  # grab held for three steps: one grab, the box held throughout
        _, _, _, _, infos = env.step({"hider_0": np.array([1, 1, 1, 1, 0]), "seeker_0": IDLE})
        assert infos["hider_0"]["holding"] == 0 and infos["hider_0"]["grabs"] == {"hider": 1, "seeker": 0}
    _, _, _, _, infos = env.step({"hider_0": np.array([1, 1, 1, 0, 1]), "seeker_0": IDLE})  # let go, lock it
    assert infos["hider_0"]["holding"] == -1 and infos["hider_0"]["locks"] == {"hider": 1, "seeker": 0}
    assert infos["hider_0"]["locked_boxes"] == {"hider": 1, "seeker": 0}
    state = env.state()
    assert state.shape == env.state_space.shape == (2 + 2 * 8 + 8,) and state.dtype == np.float32
    np.testing.assert_allclose(state[:2], [1.0, 4 / 10])  # still preparing (4 of 5 steps), time 4 / max_cycles
    np.testing.assert_allclose(state[2:10], [1, 2 / 12, 2 / 12, 0, 0, 1, 0, 0], atol=1e-6)  # the hider, holding nothing
    np.testing.assert_allclose(state[-8:], [3.2 / 12, 2 / 12, 0, 0, 1, 0, 1, 0], atol=1e-3)  # the plank, locked by hiders


def test_state_needs_a_reset_with_its_own_name():
    with pytest.raises(RuntimeError) as error:
        parallel_env().state()
    assert str(error.value) == "state() called before reset() (or after close()); call reset() first"


def test_frames_follow_the_plan_of_each_episode_and_v0_draws_walls_by_cell():
    from envs.hide_and_seek import drawing
    from envs.hide_and_seek.hide_and_seek import parallel_env_v0

    env = parallel_env(layout="rooms", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    env.reset(seed=1)  # a new random plan
    fresh = parallel_env(layout="rooms", render_mode="rgb_array")
    fresh.reset(seed=1)
    np.testing.assert_array_equal(env.render(), fresh.render())
    v0 = parallel_env_v0(render_mode="rgb_array")
    v0.reset(seed=0)
    v0.render()
    np.testing.assert_array_equal(np.asarray(v0._floor_cache[1]), np.asarray(drawing.floor(v0.plan)))  # thick walls: by cell
    v1 = parallel_env(render_mode="rgb_array")
    v1.reset(seed=0)
    v1.render()
    np.testing.assert_array_equal(np.asarray(v1._floor_cache[1]), np.asarray(drawing.floor(v1.plan, v1.arena.static_boxes)))


def test_the_v0_vector_env_takes_the_keywords():
    from envs.hide_and_seek.hide_and_seek import vector_env_v0

    vec = vector_env_v0(num_envs=2, n_hiders=1, n_seekers=1, n_boxes=0)
    assert vec.num_envs == 4
    vec.close()


@pytest.mark.parametrize("bad", [np.array([1.5, 1, 1, 0, 0]), np.array([1, 1, 1, 0, 0, 0]), np.array([1, 1, 1, 0, 3])])
def test_arrays_for_every_agent_are_checked_too(bad):
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=0)
    env.reset(seed=0)
    with pytest.raises(ValueError) as error:
        env.step({"hider_0": bad, "seeker_0": bad.copy()})
    assert str(error.value).startswith("actions['hider_0']: must be 5 integers in MultiDiscrete([3, 3, 3, 2, 3])")


def test_v0_refuses_v1_s_unlock_value():
    from envs.hide_and_seek.hide_and_seek import parallel_env_v0

    env = parallel_env_v0(n_hiders=1, n_seekers=1, n_boxes=0)
    env.reset(seed=0)
    with pytest.raises(ValueError) as error:
        env.step({"hider_0": [1, 1, 1, 0, 2], "seeker_0": [1, 1, 1, 0, 0]})
    assert str(error.value) == ("actions['hider_0']: must be 5 integers in MultiDiscrete([3, 3, 3, 2, 2]) "
                                "(drive x, drive y, turn, grab, lock), got [1, 1, 1, 0, 2]")


def test_unlocking_takes_unlock_steps_in_a_row():
    env = plank_scene()
    _, _, _, _, infos = env.step({"hider_0": np.array([1, 1, 1, 0, 1]), "seeker_0": IDLE})
    assert infos["hider_0"]["locked_boxes"] == {"hider": 1, "seeker": 0}
    for k in range(1, env.config.unlock_steps + 1):
        _, _, _, _, infos = env.step({"hider_0": np.array([1, 1, 1, 0, 2]), "seeker_0": IDLE})
        unlocked = k == env.config.unlock_steps
        assert infos["hider_0"]["locked_boxes"] == {"hider": 0 if unlocked else 1, "seeker": 0}, k
        assert infos["hider_0"]["unlocks"] == {"hider": int(unlocked), "seeker": 0}, k


def test_a_box_a_seeker_locks_counts_for_the_seekers():
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.0, max_cycles=30)
    env.reset(seed=0, options={"agent_positions": {"seeker_0": (2.0, 2.0), "hider_0": (10.0, 10.0)},
                               "agent_headings": {"seeker_0": 0.0, "hider_0": 0.0},
                               "box_positions": [[3.2, 2.0]], "box_angles": [0.0]})
    _, _, _, _, infos = env.step({"seeker_0": np.array([1, 1, 1, 0, 1]), "hider_0": IDLE})
    assert infos["hider_0"]["locked_boxes"] == {"hider": 0, "seeker": 1}
    assert infos["hider_0"]["locks"] == {"hider": 0, "seeker": 1}


def test_seen_is_per_hider():
    env = parallel_env(n_hiders=2, n_seekers=1, n_boxes=0, prep_fraction=0.0)
    _, infos = env.reset(seed=0, options={
        "agent_positions": {"hider_0": (1.5, 1.5), "hider_1": (10.5, 10.5), "seeker_0": (4.5, 1.5)},
        "agent_headings": {"seeker_0": math.pi, "hider_0": 0.0, "hider_1": 0.0}})
    assert {a: infos[a]["seen"] for a in env.agents} == {"hider_0": True, "hider_1": False, "seeker_0": True}


def test_a_new_plan_gets_its_own_walls():
    from marl.floorplan import thin_wall_rectangles

    env = parallel_env(layout="rooms")
    for seed in (1, 2):
        env.reset(seed=seed)
        walls = thin_wall_rectangles(env.plan, env.config.wall_thickness)
        np.testing.assert_array_equal(np.asarray(env.arena.static_boxes)[: len(walls)], walls)


def test_the_vector_env_starts_each_arena_as_the_parallel_env_does():
    from envs.hide_and_seek.hide_and_seek import vector_env

    vec = vector_env(num_envs=2, n_hiders=1, n_seekers=1, n_boxes=1)
    obs, _ = vec.reset(seed=5)
    for k in range(2):
        single = parallel_env(n_hiders=1, n_seekers=1, n_boxes=1)
        expected, _ = single.reset(seed=5 + k)
        np.testing.assert_array_equal(obs[2 * k], expected["hider_0"])
        np.testing.assert_array_equal(obs[2 * k + 1], expected["seeker_0"])
    vec.close()


def test_a_plank_reads_its_half_turn_symmetric_angle_and_one_preparation_step_counts():
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.1, max_cycles=10)  # one preparation step
    obs, infos = env.reset(seed=0, options={
        "agent_positions": {"hider_0": (2.0, 2.0), "seeker_0": (10.0, 10.0)},
        "agent_headings": {"hider_0": 0.0, "seeker_0": 0.0}, "box_positions": [[3.5, 2.0]], "box_angles": [math.pi / 4]})
    layout = env.observation_layout
    assert layout.columns("boxes")[5:7] == ("cos_2b", "sin_2b")
    box = obs["hider_0"][layout.slice("boxes")]
    np.testing.assert_allclose(box[:7], [1, 1.5 / 12, 0, 0, 0, 0, 1], atol=1e-6)  # a plank at 45 degrees: 2b = 90 degrees
    assert infos["hider_0"]["preparation"] is True and obs["hider_0"][layout.slice("preparation")][0] == 1.0
    _, rewards, _, _, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
    assert rewards == {"hider_0": 0.0, "seeker_0": 0.0} and infos["hider_0"]["preparation"] is True
    _, rewards, _, _, infos = env.step({"hider_0": IDLE, "seeker_0": IDLE})
    assert infos["hider_0"]["preparation"] is False


def test_v1_takes_the_unlock_value_as_a_list():
    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=0)
    env.reset(seed=0)
    env.step({"hider_0": [1, 1, 1, 0, 2], "seeker_0": [1, 1, 1, 0, 0]})  # 2 (hold to unlock) is a v1 lock value


def test_boxes_spawn_in_the_room_even_when_hiders_spawn_on_the_plan():
    for seed in range(5):
        env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=2, hider_spawn="plan", box_spawn="room")
        env.reset(seed=seed)
        cells = {(int(y), int(x)) for x, y in env._box_pos.tolist()}
        assert cells <= env.room.cells, seed


def test_seekers_are_pinned_rigid_through_a_single_preparation_step():
    import pymunk

    env = parallel_env(n_hiders=1, n_seekers=1, n_boxes=0, prep_fraction=0.1, max_cycles=10)  # one preparation step
    env.reset(seed=0)
    assert env.arena.bodies[1].body_type == pymunk.Body.KINEMATIC
    env.step({"hider_0": IDLE, "seeker_0": IDLE})
    assert env.arena.bodies[1].body_type == pymunk.Body.DYNAMIC  # let go when play starts


def test_v0_locks_when_every_agent_presses_at_once():
    from envs.hide_and_seek.hide_and_seek import parallel_env_v0

    env = parallel_env_v0(n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.0)
    env.reset(seed=0, options={"agent_positions": {"hider_0": (2.0, 2.0), "seeker_0": (10.0, 10.0)},
                               "agent_headings": {"hider_0": 0.0, "seeker_0": 0.0},
                               "box_positions": [[3.0, 2.0]], "box_angles": [0.0]})
    press = np.array([1, 1, 1, 0, 1])
    _, _, _, _, infos = env.step({"hider_0": press, "seeker_0": press.copy()})  # both press: the hider's box locks
    assert infos["hider_0"]["locked_boxes"] == {"hider": 1, "seeker": 0}
