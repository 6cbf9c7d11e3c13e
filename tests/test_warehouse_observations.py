"""warehouse_v0's agents, spaces and observations: every field of hand-placed scenes (compiled kernels
and numpy twins alike), the robot rays, the target station (the nearest reachable one; the one a
robot stands on), a full-speed step read back, the spaces' bounds and dtypes, ``agent_id``'s one-hot
robot index, and the AEC and vector entry points taking the same keywords.

(Metadata, cached spaces, every observation inside its space: the env contract, test_env_contract.py.)
"""

from __future__ import annotations

import numpy as np
import pytest

from envs import warehouse_v0
from envs.warehouse.warehouse import parallel_env

# tiny:   C..M     (width 4, height 3; x east, y south; max(width, height) = 4, width * height = 12)
#         .#..
#         R...


def scene(use_compiled: bool, **kwargs):
    env = parallel_env(layout="tiny", n_robots=2, n_rays=4, **kwargs)
    if not use_compiled and env.use_compiled:
        env.use_compiled = False
    return env


@pytest.mark.parametrize("use_compiled", [True, False])
def test_observation_fields_of_a_hand_placed_scene(use_compiled):
    env = scene(use_compiled, n_neighbours=2, agent_id=True)
    obs, infos = env.reset(seed=0, options={"start_cells": [(2, 0), (0, 2)], "loaded": [False, True]})
    assert infos == {"robot_0": {"deliveries": 0, "collisions": 0, "loaded": False, "cell_row": 2, "cell_col": 0},
                     "robot_1": {"deliveries": 0, "collisions": 0, "loaded": True, "cell_row": 0, "cell_col": 2}}
    layout = env.observation_layout
    assert layout.names == ("position", "velocity", "loaded", "target_vector", "target_path", "rays_static",
                            "rays_robots", "neighbours", "robot_id")
    assert [size for _, _, size in layout.fields] == [2, 2, 1, 2, 1, 4, 4, 6, 2] and env.obs_size == 24
    assert layout.columns("neighbours") == ("dx", "dy", "present")
    assert env.observation_space("robot_0").shape == (24,)
    o0, o1 = obs["robot_0"], obs["robot_1"]
    take = lambda o, name: o[layout.slice(name)]  # noqa: E731
    # robot_0: centre (0.5, 2.5), empty: target the Cutting cell (0, 0), centre (0.5, 0.5), 2 cells away
    np.testing.assert_allclose(take(o0, "position"), [0.5 / 4, 2.5 / 3], rtol=1e-6)
    np.testing.assert_array_equal(take(o0, "velocity"), [0, 0])
    assert take(o0, "loaded")[0] == 0.0
    np.testing.assert_allclose(take(o0, "target_vector"), [0.0, -2.0 / 4], atol=1e-7)
    np.testing.assert_allclose(take(o0, "target_path"), [2 / 12], rtol=1e-6)
    # rays east, north, west, south from the centre to the plan's edge, over ray_range 5
    np.testing.assert_allclose(take(o0, "rays_static"), [3.5 / 5, 2.5 / 5, 0.5 / 5, 0.5 / 5], rtol=1e-6)
    np.testing.assert_array_equal(take(o0, "rays_robots"), [1, 1, 1, 1])
    np.testing.assert_allclose(take(o0, "neighbours"), [2.0 / 4, -2.0 / 4, 1, 0, 0, 0], atol=1e-7)
    np.testing.assert_array_equal(take(o0, "robot_id"), [1, 0])
    # robot_1: centre (2.5, 0.5), loaded: target the Makeup cell (0, 3), centre (3.5, 0.5), 1 cell away
    np.testing.assert_allclose(take(o1, "position"), [2.5 / 4, 0.5 / 3], rtol=1e-6)
    assert take(o1, "loaded")[0] == 1.0
    np.testing.assert_allclose(take(o1, "target_vector"), [1.0 / 4, 0.0], atol=1e-7)
    np.testing.assert_allclose(take(o1, "target_path"), [1 / 12], rtol=1e-6)
    np.testing.assert_allclose(take(o1, "rays_static"), [1.5 / 5, 0.5 / 5, 2.5 / 5, 2.5 / 5], rtol=1e-6)
    np.testing.assert_allclose(take(o1, "neighbours"), [-2.0 / 4, 2.0 / 4, 1, 0, 0, 0], atol=1e-7)
    np.testing.assert_array_equal(take(o1, "robot_id"), [0, 1])
    assert all(env.observation_space(a).contains(obs[a]) for a in env.agents)


@pytest.mark.parametrize("use_compiled", [True, False])
def test_robot_rays_see_the_other_robot_and_a_full_speed_step_reads_back(use_compiled):
    env = scene(use_compiled, n_neighbours=1, continuous=True)
    radius = env.config.agent_spec.radius
    obs, _ = env.reset(seed=0, options={"start_cells": [(2, 0), (2, 3)]})
    layout = env.observation_layout
    # the other robot's near edge is 3 - radius away along the row, east for robot_0 and west for robot_1
    np.testing.assert_allclose(obs["robot_0"][layout.slice("rays_robots")], [(3 - radius) / 5, 1, 1, 1], rtol=1e-6)
    np.testing.assert_allclose(obs["robot_1"][layout.slice("rays_robots")], [1, 1, (3 - radius) / 5, 1], rtol=1e-6)
    # robot_1, empty at (2, 3): Cutting is 5 cells away by path, at (0.5, 0.5)
    np.testing.assert_allclose(obs["robot_1"][layout.slice("target_vector")], [-3.0 / 4, -2.0 / 4], rtol=1e-6)
    np.testing.assert_allclose(obs["robot_1"][layout.slice("target_path")], [5 / 12], rtol=1e-6)
    north = np.array([0.0, -1.0], dtype=np.float32)
    obs, rewards, terms, truncs, infos = env.step({"robot_0": north, "robot_1": np.zeros(2, dtype=np.float32)})
    o0 = obs["robot_0"]
    np.testing.assert_allclose(o0[layout.slice("velocity")], [0.0, -1.0], atol=1e-3)  # top speed north, / top speed
    assert infos["robot_0"] == {"deliveries": 0, "collisions": 0, "loaded": True, "cell_row": 0, "cell_col": 0}  # picked up in Cutting
    for info in infos.values():  # plain Python types, counts as ints
        assert [type(info[k]) for k in ("deliveries", "collisions", "loaded", "cell_row", "cell_col")] == [int, int, bool, int, int]
    assert o0[layout.slice("loaded")][0] == 1.0
    # now loaded: the target is Makeup (0, 3), 3 cells east
    y = o0[layout.slice("position")][1] * 3
    np.testing.assert_allclose(o0[layout.slice("target_vector")], [3.0 / 4, (0.5 - y) / 4], atol=1e-6)
    np.testing.assert_allclose(o0[layout.slice("target_path")], [3 / 12], rtol=1e-6)
    assert rewards == {"robot_0": pytest.approx(env.config.living_penalty), "robot_1": pytest.approx(env.config.living_penalty)}
    assert terms == {"robot_0": False, "robot_1": False} and truncs == {"robot_0": False, "robot_1": False}


def test_the_target_is_the_nearest_reachable_station_and_a_robot_on_one_aims_at_it():
    # two rooms with their own Cutting and Makeup: a station behind the wall is unreachable, never the target
    env = parallel_env(layout=["C.M#M.C", "...#..."], n_robots=2)
    obs, _ = env.reset(seed=0, options={"start_cells": [(1, 1), (1, 5)]})
    layout = env.observation_layout
    span, cells = 7, 14
    np.testing.assert_allclose(obs["robot_0"][layout.slice("target_vector")], [-1 / span, -1 / span], rtol=1e-6)
    np.testing.assert_allclose(obs["robot_1"][layout.slice("target_vector")], [1 / span, -1 / span], rtol=1e-6)
    for agent in env.agents:
        np.testing.assert_allclose(obs[agent][layout.slice("target_path")], [2 / cells], rtol=1e-6)
    # garment has a column of Cutting cells: an empty robot standing on one aims at that one (0 away)
    garment = parallel_env(layout="garment", n_robots=1)
    obs, _ = garment.reset(seed=0, options={"start_cells": [(2, 0)]})
    layout = garment.observation_layout
    np.testing.assert_array_equal(obs["robot_0"][layout.slice("target_vector")], [0, 0])
    np.testing.assert_array_equal(obs["robot_0"][layout.slice("target_path")], [0])


def test_robots_are_named_by_index_and_their_spaces_sized_by_the_observation():
    env = warehouse_v0.parallel_env(n_robots=3)
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2"]
    assert env.observation_space("robot_0").shape == (env.obs_size,)
    assert env.action_space("robot_1").n == 5


def test_agent_id_appends_a_one_hot_robot_index():
    plain = warehouse_v0.parallel_env(n_robots=3)
    env = warehouse_v0.parallel_env(n_robots=3, agent_id=True)
    obs, _ = env.reset(seed=0)
    base, _ = plain.reset(seed=0)
    assert env.observation_space("robot_0").shape == (plain.obs_size + 3,)
    for i, agent in enumerate(env.possible_agents):
        assert obs[agent][-3:].tolist() == [float(j == i) for j in range(3)]
        assert np.array_equal(obs[agent][:-3], base[agent])  # nothing else changes


def test_the_observation_space_bounds_are_the_documented_ranges():
    env = parallel_env(layout="tiny", n_robots=2, n_rays=3, n_neighbours=2, agent_id=True)
    space = env.observation_space("robot_0")
    assert space.dtype == np.float32 and space.low.dtype == np.float32 and space.high.dtype == np.float32
    layout = env.observation_layout
    expected = {  # field: (low, high), from the module docstring's table
        "position": ([0, 0], [1, 1]), "velocity": ([-2, -2], [2, 2]), "loaded": ([0], [1]),
        "target_vector": ([-1, -1], [1, 1]), "target_path": ([0], [1]), "rays_static": ([0] * 3, [1] * 3),
        "rays_robots": ([0] * 3, [1] * 3), "neighbours": ([-1, -1, 0] * 2, [1, 1, 1] * 2), "robot_id": ([0, 0], [1, 1]),
    }
    for name, (low, high) in expected.items():
        np.testing.assert_array_equal(space.low[layout.slice(name)], low, err_msg=name)
        np.testing.assert_array_equal(space.high[layout.slice(name)], high, err_msg=name)


def test_the_action_spaces():
    from gymnasium import spaces

    assert parallel_env(layout="tiny", n_robots=1).action_space("robot_0") == spaces.Discrete(5)
    continuous = parallel_env(layout="tiny", n_robots=1, continuous=True).action_space("robot_0")
    assert continuous == spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32) and continuous.dtype == np.float32


def test_the_aec_env_and_the_vector_env_take_the_keywords_and_defaults():
    from envs.warehouse.warehouse import env as aec_env
    from envs.warehouse.warehouse import vector_env

    single = aec_env(layout="tiny", n_robots=1)
    single.reset(seed=0)
    assert single.possible_agents == ["robot_0"]
    vec = vector_env(layout="tiny", n_robots=1)
    assert vec.num_envs == 16  # 16 arenas of one robot by default
    vec.close()
