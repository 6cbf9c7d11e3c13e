"""The compiled step kernels give the numpy twins' trajectories.

Each case runs one episode twice from the same seed with the same actions,
once through :mod:`envs.warehouse.kernels` and once through the numpy
reference, and compares every step's observations, rewards, infos and the
fleet KPIs. Robots mostly follow the nearest-station heuristic so that
pickups and deliveries (and their delivery times) happen, with random moves
mixed in so that they also collide and shove each other.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from envs import warehouse_v0
from envs.warehouse import kernels
from policies.planner import NearestStationPolicy

CASES = {
    "garment, 8 robots": dict(layout="garment", n_robots=8),
    "tiny, 1 robot": dict(layout="tiny", n_robots=1),
    "ids, 12 rays, 4 neighbours": dict(layout="garment", n_robots=5, agent_id=True, n_rays=12, n_neighbours=4),
    "no rays, no neighbours": dict(layout="large", n_robots=32, n_rays=0, n_neighbours=0),
    "continuous": dict(layout="garment", n_robots=4, continuous=True),
}


def episode(kwargs: dict, use_compiled: bool, steps: int = 250):
    env = warehouse_v0.parallel_env(max_cycles=steps, **kwargs)
    env.use_compiled = use_compiled
    heuristic = NearestStationPolicy(env)
    rng = np.random.default_rng(3)
    trace = [env.reset(seed=5)]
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
    return trace, env.kpis()


@pytest.mark.parametrize("kwargs", CASES.values(), ids=CASES.keys())
def test_compiled_step_matches_the_numpy_twin(kwargs):
    assert kernels.arrivals is not None, "numba is a dependency: the compiled kernels must be there"
    (fast, fast_kpis), (reference, reference_kpis) = episode(kwargs, True), episode(kwargs, False)
    assert fast_kpis == reference_kpis
    assert fast_kpis["deliveries"] > 0  # the delivery bookkeeping was exercised
    assert len(fast) == len(reference)
    for step_fast, step_reference in zip(fast, reference):
        obs_fast, obs_reference = step_fast[0], step_reference[0]
        for agent in obs_reference:
            # Rays differ from the numpy casts by rounding only (about 1e-12 m).
            np.testing.assert_allclose(obs_fast[agent], obs_reference[agent], rtol=0, atol=1e-6)
            assert obs_fast[agent].dtype == obs_reference[agent].dtype
        assert step_fast[1:] == step_reference[1:]  # rewards, terminations, truncations, infos


def test_without_numba_the_numpy_twins_run():
    """Where numba cannot be imported, the env falls back to numpy and gives the same episode."""
    script = (
        "import sys; sys.modules['numba'] = None  # any 'import numba' now raises ImportError\n"
        "from envs import warehouse_v0\n"
        "env = warehouse_v0.parallel_env(layout='garment', n_robots=4, max_cycles=40)\n"
        "env.reset(seed=2)\n"
        "assert not env.use_compiled\n"
        "while env.agents:\n"
        "    env.step({a: (i + env.kpis()['steps']) % 5 for i, a in enumerate(env.agents)})\n"
        "print(env.robot_cells, env.kpis())\n"
    )
    root = Path(__file__).resolve().parents[1]
    fallback = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=root, timeout=120)
    assert fallback.returncode == 0, fallback.stderr
    compiled = subprocess.run(
        [sys.executable, "-c", script.replace("sys.modules['numba'] = None", "pass").replace("assert not", "assert")],
        capture_output=True, text=True, cwd=root, timeout=120,
    )  # fmt: skip
    assert compiled.returncode == 0, compiled.stderr
    assert fallback.stdout == compiled.stdout
