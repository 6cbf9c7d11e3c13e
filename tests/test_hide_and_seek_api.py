"""hide_and_seek_v0 against PettingZoo's own API tests, on every layout, plus spaces and metadata."""

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from envs import hide_and_seek_v0
from envs.warehouse import layouts as warehouse_layouts

OPEN_PLAN = """
    H.......S
    ..#...#..
    ..B...B..
    H.......S
"""

GARMENT_FLOOR = [row.replace("C", ".").replace("M", ".").replace("R", ".") for row in warehouse_layouts.LAYOUTS["garment"].split()]

ENV_KWARGS = [
    pytest.param({"layout": "quadrant"}, id="quadrant-2v2"),
    pytest.param({"layout": "rooms", "max_cycles": 60}, id="rooms-2v2"),
    pytest.param({"layout": OPEN_PLAN, "n_hiders": 1, "n_seekers": 2, "n_boxes": 1, "max_cycles": 40}, id="text-plan-1v2"),
    # The warehouse's garment floor (its racks as walls) drawn as a hide-and-seek plan: each env names only its own layouts.
    pytest.param({"layout": GARMENT_FLOOR, "n_hiders": 3, "n_seekers": 2, "n_boxes": 0, "n_rays": 8, "max_cycles": 40}, id="garment-3v2-no-boxes"),
    pytest.param({"n_hiders": 1, "n_seekers": 1, "n_rays": 0, "vision_range": 3.0, "max_cycles": 30}, id="1v1-no-rays-short-sight"),
]


@pytest.mark.parametrize("kwargs", ENV_KWARGS)
def test_parallel_api(kwargs):
    parallel_api_test(hide_and_seek_v0.parallel_env(**kwargs), num_cycles=120)


@pytest.mark.parametrize("kwargs", ENV_KWARGS)
# The issue asks for MultiDiscrete actions; PettingZoo's test only suggests Box or Discrete.
@pytest.mark.filterwarnings("ignore:Action space for each agent probably:UserWarning")
def test_aec_api(kwargs):
    api_test(hide_and_seek_v0.env(**kwargs), num_cycles=40)


@pytest.mark.parametrize("layout", ["quadrant", "rooms"])
def test_pettingzoo_seed_test(layout):
    parallel_seed_test(lambda: hide_and_seek_v0.parallel_env(layout=layout, max_cycles=50), num_cycles=50)


def test_metadata_agents_and_spaces():
    env = hide_and_seek_v0.parallel_env(n_hiders=2, n_seekers=3, n_boxes=2)
    assert env.metadata["name"] == "hide_and_seek_v0"
    assert env.metadata["is_parallelizable"] is True
    assert env.metadata["render_modes"] == ["rgb_array"]
    assert env.possible_agents == ["hider_0", "hider_1", "seeker_0", "seeker_1", "seeker_2"]
    spaces = {id(env.observation_space(a)) for a in env.possible_agents}
    assert len(spaces) == 1 and env.observation_space("seeker_2") is env.observation_space("hider_0")
    # 11 own features, 6 per other agent, 9 per box, 30 rays.
    assert env.observation_space("hider_0").shape == (11 + 6 * 4 + 9 * 2 + 30,)
    assert env.observation_space("hider_0").dtype == np.float32
    assert env.action_space("seeker_0").nvec.tolist() == [3, 3, 3, 2, 2]


def test_episode_is_truncated_at_max_cycles_never_terminated():
    env = hide_and_seek_v0.parallel_env(max_cycles=7)
    env.reset(seed=0)
    idle = np.array([1, 1, 1, 0, 0])
    for step in range(7):
        _, _, terminations, truncations, _ = env.step({a: idle for a in env.agents})
        assert not any(terminations.values())
        assert all(truncations.values()) == (step == 6)
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_team_prep_and_time_features_in_every_observation():
    env = hide_and_seek_v0.parallel_env(max_cycles=10, prep_fraction=0.2)  # 2 preparation steps
    obs, _ = env.reset(seed=0)
    assert [obs[a][0] for a in env.possible_agents] == [1.0, 1.0, 0.0, 0.0]
    idle = np.array([1, 1, 1, 0, 0])
    flags = []
    for _ in range(4):
        flags.append((obs["hider_0"][1], obs["hider_0"][2]))
        obs, *_ = env.step({a: idle for a in env.agents})
    assert flags == [(1.0, 0.0), (1.0, np.float32(0.1)), (0.0, np.float32(0.2)), (0.0, np.float32(0.3))]
