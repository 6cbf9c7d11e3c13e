"""The compiled step kernels give the numpy twins' trajectories.

Each case runs one episode twice from the same seed with the same actions,
once through :mod:`envs.warehouse.kernels` and once through the numpy
reference, and compares every step's observations, rewards, infos and the
fleet KPIs. Robots mostly follow the nearest-station heuristic so that
pickups and deliveries (and their delivery times) happen, with random moves
mixed in so that they also collide and shove each other.
"""


import numpy as np
import pytest

from envs import warehouse_v0
from envs.warehouse import kernels
from policies.warehouse.planner import NearestStationPolicy

CASES = {
    "garment, 8 robots": dict(layout="garment", n_robots=8),
    "tiny, 1 robot": dict(layout="tiny", n_robots=1),
    "ids, 12 rays, 4 neighbours": dict(layout="garment", n_robots=5, agent_id=True, n_rays=12, n_neighbours=4),
    "no rays, no neighbours": dict(layout="large", n_robots=32, n_rays=0, n_neighbours=0),
    "continuous": dict(layout="garment", n_robots=4, continuous=True),
    "shaping, half the fleet starts loaded": dict(layout="garment", n_robots=4, shaping=0.5),
    "batch task, parts run out": dict(layout="garment", n_robots=8, task="batch", n_parts=12),
}
#: Reset options per case (default: none).
START = {"shaping, half the fleet starts loaded": {"loaded": [True, False, True, False]}}


def episode(name: str, use_compiled: bool, steps: int = 250):
    env = warehouse_v0.parallel_env(max_cycles=steps, **CASES[name])
    env.use_compiled = use_compiled
    heuristic = NearestStationPolicy(env)
    rng = np.random.default_rng(3)
    trace = [env.reset(seed=5, options=START.get(name))]
    while env.agents:
        planned = heuristic.act(env.agents)
        actions = {}
        for agent in env.agents:
            explore = rng.random() < 0.2
            if env.config.continuous:
                move = rng.uniform(-1, 1, 2) if explore else 0.8 * np.asarray([[0, 0], [0, -1], [0, 1], [-1, 0], [1, 0]][planned[agent]])
                actions[agent] = move.astype(np.float32)
            else:
                actions[agent] = int(rng.integers(5)) if explore else planned[agent]
        trace.append(env.step(actions))
    totals = {**env.kpis(), "parts_picked": env.parts_picked, "delivery_times": env.delivery_times,
              "parts_waiting": env.parts_waiting}  # fmt: skip
    return trace, totals


@pytest.mark.parametrize("name", CASES)
def test_compiled_step_matches_the_numpy_twin(name):
    assert kernels.arrivals is not None, "numba is a dependency: the compiled kernels must be there"
    (fast, fast_totals), (reference, reference_totals) = episode(name, True), episode(name, False)
    assert fast_totals == reference_totals  # KPIs, parts picked, every delivery time in order
    assert fast_totals["deliveries"] > 0  # the delivery bookkeeping was exercised
    assert len(fast) == len(reference)
    for step_fast, step_reference in zip(fast, reference):
        obs_fast, obs_reference = step_fast[0], step_reference[0]
        for agent in obs_reference:
            # Rays differ from the numpy casts by rounding only (about 1e-12 m).
            np.testing.assert_allclose(obs_fast[agent], obs_reference[agent], rtol=0, atol=1e-6)
            assert obs_fast[agent].dtype == obs_reference[agent].dtype
        assert step_fast[1:] == step_reference[1:]  # rewards, terminations, truncations, infos


def test_without_numba_the_numpy_twins_run(plays_the_same_without_numba):
    """Where numba cannot be imported, the env falls back to numpy and gives the same episode."""
    script = (
        "from envs import warehouse_v0\n"
        "env = warehouse_v0.parallel_env(layout='garment', n_robots=4, max_cycles=40)\n"
        "env.reset(seed=2)\n"
        "assert not env.use_compiled\n"
        "while env.agents:\n"
        "    env.step({a: (i + env.kpis()['steps']) % 5 for i, a in enumerate(env.agents)})\n"
        "print(env.robot_cells, env.kpis())\n"
    )
    plays_the_same_without_numba(script)


def test_arrivals_kernel_matches_the_twin_on_cell_borders_and_off_the_plan():
    """Centres exactly on borders, a hair short of one, and outside the plan (clamped to the edge cells)."""
    env = warehouse_v0.parallel_env(layout=["C...M", "....."], n_robots=8)
    start = {"start_cells": [(0, 1), (0, 2), (0, 3), (1, 0), (1, 1), (1, 2), (1, 3), (1, 4)],
             "loaded": [False, False, True, True, False, False, True, True]}  # fmt: skip
    centres = np.array(
        [
            [1.0, 0.5],  # on the border of its own cell: stays in (0, 1)
            [0.9999999999999999, 0.5],  # a hair west of the border: Cutting, picks up
            [4.0, 0.5],  # on the border, east side: Makeup, delivers
            [0.5, 1.0],  # on the border of its own cell: stays in (1, 0)
            [-0.0, 1.5],  # negative zero: (1, 0), no station
            [-0.2, 0.5],  # off the plan to the west: clamped into Cutting, picks up
            [5.3, -0.1],  # off the plan north-east: clamped into Makeup, delivers
            [4.5, 2.7],  # off the plan to the south: clamped back into (1, 4)
        ]
    )
    outcomes = {}
    for use_compiled in (True, False):
        env.reset(seed=0, options=start)
        fleet = env._batch  # the env's fleet of one: put its robots where the case says, at step 7
        fleet.use_compiled = use_compiled
        fleet.steps[0] = 7
        fleet.positions[:] = centres
        delivered = fleet.arrive()
        outcomes[use_compiled] = (env.robot_cells, env.loaded, delivered.tolist(), env.parts_picked, env.delivery_times)
    assert outcomes[True] == outcomes[False]
    cells, loaded, delivered, picked, times = outcomes[True]
    assert cells == [(0, 1), (0, 0), (0, 4), (1, 0), (1, 0), (0, 0), (0, 4), (1, 4)]
    assert loaded == [False, True, False, True, False, True, False, True]
    assert delivered == [False, False, True, False, False, False, True, False]
    assert picked == 4 + 2  # the four parts the fleet started with, and two pickups
    assert times == [7, 7]  # parts held from the start count from step 0


def test_the_compiled_kernels_are_on_whenever_numba_imports():
    import importlib.util

    assert warehouse_v0.parallel_env(layout="tiny", n_robots=1).use_compiled is (importlib.util.find_spec("numba") is not None)


def test_use_compiled_takes_only_booleans_and_needs_numba(monkeypatch):
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1)
    with pytest.raises(ValueError, match="use_compiled: must be True or False"):
        env.use_compiled = 1
    monkeypatch.setattr(kernels, "arrivals", None)  # as if numba could not be imported
    env.use_compiled = False
    with pytest.raises(ValueError, match="use_compiled: the compiled kernels need numba"):
        env.use_compiled = True
