"""Every bad input to warehouse_v0 raises a ValueError that names the parameter and what is allowed;
the accepted forms of an action (numpy integers, whole floats) act as asked."""

import numpy as np
import pytest

from envs import warehouse_v0


def cell(info: dict) -> tuple[int, int]:
    """The (row, col) a step info puts its robot on."""
    return info["cell_row"], info["cell_col"]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"layout": "nowhere"}, r"layout: unknown layout 'nowhere'; built-in layouts are \[.*'garment'"),
        ({"layout": ["....", "R..M"]}, r"layout: .*needs at least one 'C'.*no 'C' \(pickup\) cell"),
        ({"layout": ["C...", "R..."]}, r"layout: .*no 'M' \(drop\) cell"),
        ({"layout": ["C#..", "##R.", "...M"]}, r"layout: cell \(row 0, column 0\) cannot reach any drop \('M'\)"),
        ({"layout": ["C.M", "..X"]}, r"layout: unknown cell character 'X'"),
        ({"layout": ["C.M", ".."]}, r"layout: every row must have the same length"),
        ({"n_robots": 0}, r"n_robots: must lie in \[1, "),
        ({"n_robots": -3}, r"n_robots: must lie in \[1, "),
        ({"n_robots": 2.5}, r"n_robots: must be an integer"),
        ({"layout": "tiny", "n_robots": 12}, r"n_robots: layout 'tiny' has 11 free cells, so n_robots must lie in \[1, 11\], got 12"),
        ({"slip": 0.5}, r"slip: must lie in \[0, 0\.5\)"),
        ({"slip": -0.01}, r"slip: must lie in \[0, 0\.5\)"),
        ({"slip": float("nan")}, r"slip: must be a number in \[0, 0\.5\)"),
        ({"max_cycles": 0}, r"max_cycles: must lie in \[1, "),
        ({"render_mode": "ansi"}, r"render_mode: must be None or one of \['rgb_array', 'human'\]"),
        ({"continuous": "yes"}, r"continuous: must be True or False"),
        ({"n_rays": -1}, r"n_rays: must lie in \[0, 360\]"),
    ],
)
def test_bad_construction_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        warehouse_v0.parallel_env(**kwargs)


@pytest.fixture
def env():
    e = warehouse_v0.parallel_env(layout="garment", n_robots=2)
    e.reset(seed=0)
    return e


@pytest.mark.parametrize("bad", [5, -1, 2.5, "north", None, True, np.array([1, 2])])
def test_invalid_discrete_action_value(env, bad):
    with pytest.raises(ValueError, match=r"actions\['robot_0'\]: must be an integer in \{0, 1, 2, 3, 4\}"):
        env.step({"robot_0": bad, "robot_1": 0})


def test_numpy_integer_actions_are_accepted_and_executed():
    env = warehouse_v0.parallel_env(layout="garment", n_robots=3, slip=0.0)
    env.reset(seed=0, options={"start_cells": [(4, 3), (4, 8), (4, 12)]})
    env.step({"robot_0": np.int64(1), "robot_1": np.array(2), "robot_2": np.array([4], dtype=np.int32)})
    assert env.robot_cells == [(3, 3), (5, 8), (4, 13)]  # north, south, east: what was asked


def test_a_whole_float_is_a_discrete_action():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1, slip=0.0)
    env.reset(seed=0, options={"start_cells": [(2, 0)]})
    _, _, _, _, infos = env.step({"robot_0": 4.0})  # east, as a float
    assert cell(infos["robot_0"]) == (2, 1)


@pytest.mark.parametrize(
    "bad",
    [[np.nan, 0.0], [0.0, np.inf], [1.5, 0.0], [0.1], [0.1, 0.2, 0.3], "fast"],
)
def test_invalid_continuous_action(bad):
    env = warehouse_v0.parallel_env(layout="garment", n_robots=1, continuous=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions\['robot_0'\]: a continuous action must be 2 finite numbers in \[-1, 1\]"):
        env.step({"robot_0": bad})


def test_a_ragged_continuous_action_gets_the_clear_message():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2, n_rays=4, continuous=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions\['robot_0'\]: a continuous action must be 2 finite numbers in \[-1, 1\]"):
        env.step({"robot_0": [[0.5, 0.5], [0.1]], "robot_1": np.zeros(2)})


def test_bad_start_state_options():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1)
    with pytest.raises(ValueError, match=r"options\['start_cells'\]: \(1, 1\) is not a free cell"):
        env.reset(options={"start_cells": [(1, 1)]})
    with pytest.raises(ValueError, match=r"options\['start_cells'\]: need 1 cells"):
        env.reset(options={"start_cells": [(0, 0), (0, 1)]})
    with pytest.raises(ValueError, match=r"options\['loaded'\]: need 1 booleans"):
        env.reset(options={"loaded": [1]})


def test_numpy_numbers_are_accepted_as_config_values():
    env = warehouse_v0.parallel_env(n_robots=np.int64(3), slip=np.float32(0.1), max_cycles=np.int32(10))
    assert len(env.possible_agents) == 3


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"robots": 4}, r"robots: not a keyword of this env; its keywords are \['layout', 'n_robots'"),
        ({"dt": -1.0}, r"dt: must lie in"),
        ({"move_substeps": 0}, r"move_substeps: must lie in \[1, 1000\]"),
        ({"arrival_tolerance": -5}, r"arrival_tolerance: must lie in"),
    ],
)
def test_unknown_keywords_and_bad_physics_settings(kwargs, message):
    with pytest.raises(ValueError, match=message):
        warehouse_v0.parallel_env(**kwargs)


@pytest.mark.parametrize("seed", [-1, 1.5, "7", True])
def test_bad_seed_names_the_parameter(seed):
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1)
    with pytest.raises(ValueError, match=r"seed: must be None or an integer >= 0"):
        env.reset(seed=seed)
    env.reset(seed=np.int64(3))  # numpy integers are fine
