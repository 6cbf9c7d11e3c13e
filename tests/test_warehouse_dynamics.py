"""warehouse_v0 behaviour: grid moves executed by physics, pickups, deliveries, rewards, KPIs."""

import numpy as np
import pytest

from envs import warehouse_v0
from marl.motion import Action

N, S, W, E, STAY = Action.NORTH, Action.SOUTH, Action.WEST, Action.EAST, Action.STAY


def cell(info: dict) -> tuple[int, int]:
    """The (row, col) a step info puts its robot on."""
    return info["cell_row"], info["cell_col"]


def make(layout="tiny", n_robots=1, **kwargs):
    kwargs.setdefault("slip", 0.0)
    return warehouse_v0.parallel_env(layout=layout, n_robots=n_robots, **kwargs)


def test_tiny_delivery_cycle_rewards_and_kpis():
    env = make()
    _, infos = env.reset(seed=0)
    assert infos["robot_0"] == {"deliveries": 0, "collisions": 0, "loaded": False, "cell_row": 2, "cell_col": 0}  # the R cell, bottom left
    rewards = []
    for action in (N, N, E, E, E):  # up to Cutting, then along the top row to Makeup
        _, r, _, _, infos = env.step({"robot_0": int(action)})
        rewards.append(r["robot_0"])
        if cell(infos["robot_0"]) == (0, 0):
            assert infos["robot_0"]["loaded"] is True
    assert infos["robot_0"] == {"deliveries": 1, "collisions": 0, "loaded": False, "cell_row": 0, "cell_col": 3}
    assert rewards == pytest.approx([-0.01, -0.01, -0.01, -0.01, 1.0 - 0.01])
    kpis = env.kpis()
    assert kpis["deliveries"] == 1 and kpis["collisions"] == 0 and kpis["steps"] == 5
    assert kpis["mean_delivery_time"] == 3.0  # picked up at step 2, delivered at step 5
    assert kpis["deliveries_per_100_steps"] == pytest.approx(20.0)
    assert env.parts_picked == 1


def test_blocked_moves_leave_the_robot_in_its_cell_and_cost_a_collision():
    env = make()
    env.reset(seed=0, options={"start_cells": [(1, 0)]})
    before = env.robot_positions
    for action in (E, W):  # east is the obstacle at (1, 1); west is the boundary
        _, r, _, _, infos = env.step({"robot_0": int(action)})
        assert cell(infos["robot_0"]) == (1, 0)
        assert r["robot_0"] == pytest.approx(-0.01 - 0.05)
    assert infos["robot_0"]["collisions"] == 2
    assert np.allclose(env.robot_positions, before, atol=0.03)  # settled back on the cell centre


def test_pickup_and_delivery_happen_only_on_entering():
    env = make()
    env.reset(seed=0, options={"start_cells": [(1, 0)]})
    env.step({"robot_0": int(N)})  # enters Cutting: picks up
    assert env.loaded == [True]
    env.step({"robot_0": int(STAY)})
    env.step({"robot_0": int(S)})
    env.step({"robot_0": int(N)})  # re-entering Cutting loaded: nothing happens
    assert env.loaded == [True] and env.parts_picked == 1
    env.reset(seed=0, options={"start_cells": [(0, 3)], "loaded": [True]})
    _, r, _, _, _ = env.step({"robot_0": int(STAY)})  # staying on Makeup delivers nothing
    assert env.loaded == [True] and r["robot_0"] == pytest.approx(-0.01)


@pytest.mark.parametrize("use_compiled", [True, False])
def test_only_a_robot_that_enters_cutting_picks_up(use_compiled):
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2, n_rays=4, n_neighbours=1)  # the default slip
    if not use_compiled and env.use_compiled:
        env.use_compiled = False
    env.reset(seed=0, options={"start_cells": [(0, 0), (2, 3)]})  # robot_0 starts on Cutting, empty
    _, _, _, _, infos = env.step({"robot_0": 0, "robot_1": 1})  # robot_0 stays, robot_1 moves north
    assert cell(infos["robot_1"]) == (1, 3) and cell(infos["robot_0"]) == (0, 0)  # (seed 0: no slip)
    assert infos["robot_0"]["loaded"] is False and env.parts_picked == 0  # staying on Cutting picks nothing up
    assert env.loaded == [False, False]


def test_a_move_counts_only_within_the_arrival_tolerance():
    # eight move substeps leave the robot between 0.15 and 0.2 m short of the next cell's centre
    for tolerance, moved in ((0.2, True), (0.15, False)):
        env = warehouse_v0.parallel_env(layout="tiny", n_robots=1, slip=0.0, move_substeps=8, arrival_tolerance=tolerance)
        env.reset(seed=0, options={"start_cells": [(2, 0)]})
        _, _, _, _, infos = env.step({"robot_0": 4})  # east
        assert cell(infos["robot_0"]) == ((2, 1) if moved else (2, 0)), tolerance


def test_two_robots_contesting_a_cell_both_stay_and_both_collide():
    env = make(layout=["C...M"], n_robots=2)
    env.reset(seed=0, options={"start_cells": [(0, 1), (0, 3)]})
    _, r, _, _, infos = env.step({"robot_0": int(E), "robot_1": int(W)})
    assert env.robot_cells == [(0, 1), (0, 3)]
    assert [infos[a]["collisions"] for a in ("robot_0", "robot_1")] == [1, 1]
    assert r["robot_0"] == pytest.approx(-0.06)


def test_a_robot_following_another_moves_with_it():
    env = make(layout=["C....M"], n_robots=2)
    env.reset(seed=0, options={"start_cells": [(0, 1), (0, 2)]})
    _, _, _, _, infos = env.step({"robot_0": int(E), "robot_1": int(E)})
    assert env.robot_cells == [(0, 2), (0, 3)]
    assert infos["robot_0"]["collisions"] == 0


def test_head_on_swap_is_blocked():
    env = make(layout=["C...M"], n_robots=2)
    env.reset(seed=0, options={"start_cells": [(0, 1), (0, 2)]})
    env.step({"robot_0": int(E), "robot_1": int(W)})
    assert env.robot_cells == [(0, 1), (0, 2)]


def test_slip_sends_some_moves_sideways():
    env = make(layout=["C....", ".....", "....M"], slip=0.25, max_cycles=10_000)
    env.reset(seed=5, options={"start_cells": [(1, 2)]})
    outcomes = []
    for _ in range(400):
        env.reset(options={"start_cells": [(1, 2)]})
        env.step({"robot_0": int(E)})
        outcomes.append(env.robot_cells[0])
    counts = {cell: outcomes.count(cell) / len(outcomes) for cell in set(outcomes)}
    assert set(counts) == {(1, 3), (0, 2), (2, 2)}  # east, or a quarter turn either side
    assert counts[(1, 3)] == pytest.approx(0.5, abs=0.08)
    assert counts[(0, 2)] == pytest.approx(0.25, abs=0.07)  # each side its own slip share
    assert counts[(2, 2)] == pytest.approx(0.25, abs=0.07)


def test_continuous_action_drives_at_the_commanded_velocity_and_walls_stop_it():
    env = warehouse_v0.parallel_env(layout=["C.........M"], n_robots=1, continuous=True)
    env.reset(seed=0, options={"start_cells": [(0, 5)]})
    x0 = env.robot_positions[0, 0]
    obs, *_ = env.step({"robot_0": np.array([0.5, 0.0], dtype=np.float32)})
    moved = env.robot_positions[0, 0] - x0
    step_s = env.config.step_seconds
    assert moved == pytest.approx(0.5 * 4.0 * step_s, rel=0.1)  # half top speed (4 m/s)
    assert obs["robot_0"][2] == pytest.approx(0.5, abs=0.05)  # velocity / top speed
    for _ in range(10):
        _, _, _, _, infos = env.step({"robot_0": np.array([1.0, 0.0], dtype=np.float32)})
    x, y = env.robot_positions[0]
    assert x == pytest.approx(11.0 - 0.35, abs=0.05) and y == pytest.approx(0.5, abs=0.01)
    assert cell(infos["robot_0"]) == (0, 10) and infos["robot_0"]["collisions"] >= 1
    for _ in range(10):
        env.step({"robot_0": np.array([-1.0, 0.0], dtype=np.float32)})
    assert env.loaded == [True]  # entered Cutting at the west end


def test_observation_fields_for_a_known_state():
    env = make(n_rays=4, n_neighbours=1)
    obs, _ = env.reset(seed=0, options={"start_cells": [(2, 0)]})
    o = obs["robot_0"]
    assert o[0:2] == pytest.approx([0.5 / 4, 2.5 / 3])  # position / (width, height)
    assert o[2:5] == pytest.approx([0, 0, 0])  # at rest, empty
    # Nearest Cutting cell is (0, 0): 2 cells north; vector / max(width, height) = 4.
    assert o[5:7] == pytest.approx([0.0, -2.0 / 4])
    assert o[7] == pytest.approx(2 / 12)
    # Rays east, north, west, south (range 5): east runs 3.5 m to the boundary;
    # north meets nothing until the boundary 2.5 m up; west and south the boundary at 0.5 m.
    assert o[8:12] == pytest.approx(np.array([3.5, 2.5, 0.5, 0.5]) / 5.0)
    assert o[12:16] == pytest.approx([1, 1, 1, 1])  # no other robot
    assert o[16:19] == pytest.approx([0, 0, 0])  # neighbour slot empty


def test_potential_shaping_rewards_progress_through_the_delivery_cycle():
    env = make(shaping=0.1, shaping_gamma=0.9)
    env.reset(seed=0)  # at (2, 0): 2 cells from Cutting, then 3 from Cutting to Makeup
    _, r, _, _, _ = env.step({"robot_0": int(N)})  # 1 + 3 left
    assert r["robot_0"] == pytest.approx(-0.01 + 0.1 * (0.9 * -4 - (-5)))
    _, r, _, _, _ = env.step({"robot_0": int(S)})  # back: 2 + 3 left again
    assert r["robot_0"] == pytest.approx(-0.01 + 0.1 * (0.9 * -5 - (-4)))
    env.step({"robot_0": int(N)})
    _, r, _, _, _ = env.step({"robot_0": int(N)})  # picks up: 3 left, no drop in potential
    assert env.loaded == [True]
    assert r["robot_0"] == pytest.approx(-0.01 + 0.1 * (0.9 * -3 - (-4)))
    assert env.kpis()["deliveries"] == 0


def test_shaping_is_off_by_default_and_validated():
    assert warehouse_v0.parallel_env().config.shaping == 0.0
    with pytest.raises(ValueError, match=r"shaping: must lie in \[0.0, 10.0\]"):
        make(shaping=-1.0)


def test_parts_are_conserved_when_robots_start_loaded():
    env = make(layout=["C...M"], n_robots=2)
    env.reset(seed=0, options={"start_cells": [(0, 3), (0, 1)], "loaded": [True, False]})
    env.step({"robot_0": int(E), "robot_1": int(STAY)})  # robot_0 delivers the part it started with
    assert env.kpis()["deliveries"] == 1
    assert env.parts_picked == env.kpis()["deliveries"] + sum(env.loaded)


def test_compiled_neighbour_features_match_numpy():
    from marl import kernels

    assert kernels.available()
    env = warehouse_v0.parallel_env(layout="garment", n_robots=8, n_neighbours=3)
    env.reset(seed=4)
    rng = np.random.default_rng(4)

    fleet = env._batch  # the env's fleet of one holds the step's tables and twins

    def compiled(pos):
        return kernels.nearest_neighbours(pos, env.config.n_neighbours, fleet.span)

    for _ in range(30):
        env.step({a: int(rng.integers(5)) for a in env.agents})
        pos = env.robot_positions
        np.testing.assert_array_equal(compiled(pos), fleet._neighbour_features_numpy(pos))
    # Ties go to the lower index in both (robots on a perfect grid are equidistant).
    tied = np.array([[1.5, 1.5], [2.5, 1.5], [0.5, 1.5], [1.5, 2.5]])
    np.testing.assert_array_equal(compiled(np.vstack([tied, tied + 10])), fleet._neighbour_features_numpy(np.vstack([tied, tied + 10])))
