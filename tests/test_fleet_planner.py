"""policies.warehouse.fleet_planner: the single-robot optimum when alone, conflict-free plans, no deadlock head-on."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from envs import warehouse_v0
from policies.warehouse.fleet_planner import FleetPlanner
from policies.warehouse.planner import ValueIterationPolicy

#: A one-lane corridor from Cutting to Makeup with one side pocket above column 3.
CORRIDOR = ["###.####", "C......M"]
#: Two lanes joined by a single rung in the middle: robots must take turns through it.
LADDER = ["C.......M", "####.####", "C.......M"]


def corridor_env(layout, cells, loaded, slip=0.0, max_cycles=200):
    env = warehouse_v0.parallel_env(layout=layout, n_robots=len(cells), slip=slip, max_cycles=max_cycles, n_rays=0, n_neighbours=0)
    observations, _ = env.reset(seed=0, options={"start_cells": cells, "loaded": loaded})
    return env, observations


def conflicts(paths: list[list[tuple[int, int]]]) -> list[str]:
    """Every vertex conflict (two robots in one cell at one step) and swap among planned paths.

    Step 0 is where the robots are, not a plan: two robots shoved together may have their
    centres in one cell (the physics allows it), so only steps 1 onwards are checked."""
    found = []
    for (i, a), (j, b) in itertools.combinations(enumerate(paths), 2):
        for t in range(1, min(len(a), len(b))):
            if a[t] == b[t]:
                found.append(f"robots {i} and {j} both in {a[t]} at step {t}")
            if t and a[t] == b[t - 1] and b[t] == a[t - 1]:
                found.append(f"robots {i} and {j} swap {a[t - 1]} <-> {b[t - 1]} at step {t}")
    return found


def test_alone_with_slip_0_it_acts_as_the_exact_optimum_in_every_state():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1, slip=0.0)
    planner, optimum = FleetPlanner(env), ValueIterationPolicy(env)
    for cell in env.plan.free_cells:
        for loaded in (False, True):
            observations, _ = env.reset(seed=0, options={"start_cells": [cell], "loaded": [loaded]})
            assert planner.act(observations) == optimum.act(observations), (cell, loaded)


def test_alone_with_slip_0_it_drives_the_exact_optimums_path():
    trajectories = []
    for make in (FleetPlanner, ValueIterationPolicy):
        env = warehouse_v0.parallel_env(layout="tiny", n_robots=1, slip=0.0, max_cycles=60)
        policy = make(env)
        observations, _ = env.reset(seed=3)
        cells = [env.robot_cells[0]]
        while env.agents:
            observations, *_ = env.step(policy.act(observations))
            cells.append(env.robot_cells[0])
        trajectories.append((cells, env.kpis()["deliveries"]))
    (planned, deliveries), (optimal, optimal_deliveries) = trajectories
    assert planned == optimal
    assert deliveries == optimal_deliveries == 60 // 6  # the tiny cycle: 3 steps each way


@pytest.mark.parametrize(
    "layout, cells, loaded",
    [
        (CORRIDOR, [(1, 1), (1, 6)], [True, False]),  # head-on
        (CORRIDOR, [(1, 1), (1, 2)], [True, True]),  # one behind the other, same way
        (LADDER, [(0, 3), (2, 5)], [True, False]),  # both want the one rung
        (LADDER, [(0, 4), (1, 4)], [False, True]),  # one in the rung, one on top of it
    ],
)
def test_plans_never_share_a_cell_nor_swap(layout, cells, loaded):
    env, observations = corridor_env(layout, cells, loaded, max_cycles=80)
    planner = FleetPlanner(env)
    while env.agents:
        actions = planner.act(observations)
        assert planner.paths[0][0] == env.robot_cells[0] and planner.paths[1][0] == env.robot_cells[1]
        assert conflicts(planner.paths) == []
        observations, *_ = env.step(actions)
    assert env.kpis()["deliveries"] >= 4  # and nobody got stuck


def test_a_fleet_never_plans_two_robots_into_one_cell_at_the_next_step():
    env = warehouse_v0.parallel_env(layout="garment", n_robots=12, max_cycles=100)
    planner = FleetPlanner(env)
    observations, _ = env.reset(seed=5)
    while env.agents:
        actions = planner.act(observations)
        first_steps = [path[:2] for path in planner.paths]  # a failed robot's plan is to stay for one step
        assert conflicts(first_steps) == []
        observations, *_ = env.step(actions)
    assert env.kpis()["deliveries"] > 0


def test_a_head_on_corridor_meeting_is_resolved_without_deadlock():
    # Robot 0 carries a part east, robot 1 heads west for a part: one must back into the pocket.
    env, observations = corridor_env(CORRIDOR, [(1, 1), (1, 6)], [True, False], max_cycles=120)
    planner = FleetPlanner(env)
    while env.agents:
        observations, _, _, _, infos = env.step(planner.act(observations))
    assert infos["robot_0"]["deliveries"] >= 3 and infos["robot_1"]["deliveries"] >= 3, infos
    assert env.kpis()["collisions"] == 0  # slip 0: the plans were executed exactly, without contact


def test_the_fleet_beats_the_congestion_blind_planner_on_garment():
    def play(make):
        env = warehouse_v0.parallel_env(layout="garment", n_robots=8, max_cycles=150)
        policy = make(env)
        observations, _ = env.reset(seed=1)
        while env.agents:
            observations, *_ = env.step(policy.act(observations))
        return env.kpis()

    planned, blind = play(FleetPlanner), play(ValueIterationPolicy)
    assert planned["deliveries"] > blind["deliveries"]
    assert planned["collisions"] * 3 < blind["collisions"]


def test_save_load_and_bad_arguments(tmp_path):
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2)
    planner = FleetPlanner(env, window=6, allow_following=False)
    loaded = FleetPlanner.load(planner.save(tmp_path / "fleet.json"), env=env)
    assert loaded.params == planner.params
    observations, _ = env.reset(seed=0)
    assert loaded.act(observations) == planner.act(observations)
    (tmp_path / "junk.json").write_text("{}")
    with pytest.raises(ValueError, match="is not a saved FleetPlanner"):
        FleetPlanner.load(tmp_path / "junk.json", env=env)
    with pytest.raises(ValueError, match="FleetPlanner.load needs the warehouse env"):
        FleetPlanner.load(tmp_path / "fleet.json")
    with pytest.raises(ValueError, match=r"window: must lie in \[1, 1000\], got 0"):
        FleetPlanner(env, window=0)
    with pytest.raises(ValueError, match="allow_following: must be True or False"):
        FleetPlanner(env, allow_following="yes")
    with pytest.raises(ValueError, match="continuous=False"):
        FleetPlanner(warehouse_v0.parallel_env(layout="tiny", n_robots=1, continuous=True))
    with pytest.raises(ValueError, match="unknown agent 'robot_9'"):
        planner.act({"robot_9": np.zeros(1)})


def test_idle_robots_make_way_for_the_last_deliveries_of_a_batch():
    # 32 robots, 40 parts: most robots are soon idle. Parked in the Makeup column they once boxed
    # in each other and the last loaded robot for good (this seed); now they drift to Cutting.
    env = warehouse_v0.parallel_env(layout="large", n_robots=32, task="batch", n_parts=40, max_cycles=400)
    planner = FleetPlanner(env)
    observations, _ = env.reset(seed=10_002)
    while env.agents:
        observations, *_ = env.step(planner.act(observations))
    assert env.kpis()["makespan"] is not None and env.kpis()["makespan"] < 250


def test_the_reservation_table_holds_a_path_s_last_cell_through_the_last_step_of_the_window():
    """``reserve(..., until=window)`` holds the path's last cell from the step after it through step
    ``window`` itself: with ``window=1`` that is the step that executes, so a robot whose plan is to
    stay (a path of one cell) keeps its cell against the robots planned after it."""
    from policies.warehouse.cooperative_astar import reserve

    n_cells = 10
    table = {}
    reserve(table, 0, [3, 4], 0, n_cells, until=4)
    assert table == {0 * n_cells + 3: 0, 1 * n_cells + 4: 0, 2 * n_cells + 4: 0, 3 * n_cells + 4: 0, 4 * n_cells + 4: 0}
    table = {}
    reserve(table, 1, [7], 0, n_cells, until=1)
    assert table == {0 * n_cells + 7: 1, 1 * n_cells + 7: 1}
    reserve(table, 2, [6, 7], 0, n_cells, until=1)  # robot 1 keeps step 1 of cell 7
    assert table[1 * n_cells + 7] == 1



def test_the_expected_cost_to_enter_a_goal_matches_the_hand_solved_corridor():
    """J* on a 1 x 3 corridor, goal the east cell, slip s = 0.1 to each side (into the walls: blocked,
    wall_weight w = 1 more): from the middle J1 = (1 + 2sw) / (1 - 2s) = 1.5; from the west end and
    from the goal itself (it must leave and enter again) J = 1 + J1 + 2s(1 + w) / (1 - 2s) = 3.
    Behind a wall no goal is reachable: inf."""
    from marl.floorplan import parse
    from policies.warehouse.cooperative_astar import SpaceTimeGrid

    grid = SpaceTimeGrid(parse(["..."]), slip=0.1, wall_weight=1.0, robot_weight=2.0, follow_cost=0.0)
    goal = np.array([False, False, True])
    np.testing.assert_allclose(grid.expected_cost_to_enter(goal), [3.0, 1.5, 3.0], rtol=0, atol=1e-8)
    walled = SpaceTimeGrid(parse([".#.."]), slip=0.0, wall_weight=1.0, robot_weight=2.0, follow_cost=0.0)
    np.testing.assert_array_equal(walled.expected_cost_to_enter(np.array([False, False, False, True])), [np.inf, np.inf, 1.0, 2.0])
    assert grid.robot_price == pytest.approx(0.2)  # a slip into a reserved robot: robot_weight x slip
