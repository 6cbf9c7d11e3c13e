"""Inputs that got a raw TypeError, a silent truncation or an AttributeError (issue 12) now get a clear error.

``reset(options=...)`` that is not a dict, ``start_cells`` / ``loaded`` options of the wrong
kind, continuous actions given as strings, and state read before ``reset()`` or after
``close()``.
"""

import numpy as np
import pytest

from envs import warehouse_v0


@pytest.mark.parametrize("options", ["abc", [1], 42, ("start_cells",)])
def test_reset_options_that_are_not_a_dict(options):
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1)
    with pytest.raises(ValueError, match=r"options: must be a dict \(or None\), got "):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize(
    "cells",
    [
        [(2.7, 0.2)],  # was truncated to (2, 0) without a word
        [(2.0, 1.0)],  # a float that happens to be whole is still not a cell index
        [("2", "1")],  # was "invalid literal for int()"
        [None],  # was a TypeError from inside marl/floorplan.py
        [(2, 1, 0)],  # a 3-tuple: was an IndexError
        [(True, 1)],
        "21",
        None,
        5,
    ],
)
def test_start_cells_of_the_wrong_kind_are_refused_naming_the_option(cells):
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1)
    with pytest.raises(ValueError, match=r"options\['start_cells'\]: must be one \(row, col\) pair of integers per robot \(1\), got"):
        env.reset(seed=0, options={"start_cells": cells})


@pytest.mark.parametrize("loaded", [None, "yes", 1, [1], [None], (0.0,)])
def test_loaded_of_the_wrong_kind_is_refused_naming_the_option(loaded):
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1)
    with pytest.raises(ValueError, match=r"options\['loaded'\]: need 1 booleans \(one per robot\), got"):
        env.reset(seed=0, options={"loaded": loaded})


def test_accepted_start_options_place_and_load_the_robots():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2)
    free = env.plan.free_cells
    env.reset(seed=0, options={"start_cells": np.array([free[0], free[3]]), "loaded": (np.bool_(True), False)})
    assert env.robot_cells == [free[0], free[3]]
    assert env.loaded == [True, False]
    assert env.robot_positions == pytest.approx(np.array([[free[0][1] + 0.5, free[0][0] + 0.5], [free[3][1] + 0.5, free[3][0] + 0.5]]))


@pytest.mark.parametrize("bad", [[0.5, "0.5"], np.array(["1", "0"]), ["0.1", "0.2"], [True, False], np.array([1, 0], dtype=object)])
def test_continuous_actions_of_non_numeric_dtype_are_refused(bad):
    env = warehouse_v0.parallel_env(layout="garment", n_robots=1, continuous=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions\['robot_0'\]: a continuous action must be 2 finite numbers in \[-1, 1\]"):
        env.step({"robot_0": bad})


@pytest.mark.parametrize("good", [[0.5, -0.5], np.array([1, 0]), np.array([0.5, 0.5], dtype=np.float32), (np.float64(0.2), 0)])
def test_numeric_continuous_actions_drive_the_robot(good):
    env = warehouse_v0.parallel_env(layout=["C....", ".....", "..R..", ".....", "....M"], n_robots=1, continuous=True)
    env.reset(seed=0)
    start = env.robot_positions[0]
    env.step({"robot_0": good})
    moved = env.robot_positions[0] - start
    wanted = np.asarray(good, dtype=float)
    assert np.dot(moved, wanted) > 0.5 * np.linalg.norm(wanted) * np.linalg.norm(moved) > 0  # along the command


READERS = [
    ("kpis()", lambda env: env.kpis()),
    ("robot_positions", lambda env: env.robot_positions),
    ("robot_cells", lambda env: env.robot_cells),
    ("loaded", lambda env: env.loaded),
    ("parts_picked", lambda env: env.parts_picked),
]


@pytest.mark.parametrize("name, read", READERS, ids=[name for name, _ in READERS])
def test_state_read_before_reset_says_to_call_reset(name, read):
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1, render_mode="rgb_array")
    with pytest.raises(RuntimeError, match=rf"^{name.replace('(', '[(]').replace(')', '[)]')} called before reset\(\) \(or after close\(\)\); call reset\(\) first$"):
        read(env)


@pytest.mark.parametrize("name, read", READERS, ids=[name for name, _ in READERS])
def test_state_read_after_close_says_to_call_reset(name, read):
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1)
    env.reset(seed=0)
    env.step({"robot_0": 1})
    env.close()
    with pytest.raises(RuntimeError, match=r"called before reset\(\) \(or after close\(\)\); call reset\(\) first"):
        read(env)
    env.reset(seed=0)  # and a reset brings it back
    assert env.kpis()["steps"] == 0
