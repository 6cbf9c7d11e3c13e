"""The compiled helper over Chipmunk changes no number: with it, without it, and part by part.

:mod:`marl.chipmunk_helper` runs the batch physics' loops (:mod:`marl.batch_physics`) and counts
collisions in C (:class:`marl.arena.Arena`). Each must play exactly what pymunk's own calls
play: every recorded trajectory digest replays without the helper (``MARL_NO_HELPER``), the
compiled counters count what the Python callbacks count, and the batch physics gives the Arena
API's positions to the bit.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from envs import warehouse_v0
from marl import chipmunk_helper
from marl.arena import AgentSpec, Arena
from marl import floorplan

from test_trajectory_digests import FRAMES, INFOS, TRAJECTORIES

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler on this machine")
def test_the_helper_is_built_where_a_compiler_exists():
    assert chipmunk_helper.available(), chipmunk_helper.why_unavailable()


def test_every_trajectory_digest_replays_without_the_helper():
    script = (
        "import json, sys\n"
        "sys.path.insert(0, 'tests')\n"
        "from marl import chipmunk_helper\n"
        "assert not chipmunk_helper.available() and chipmunk_helper.why_unavailable() == 'MARL_NO_HELPER is set'\n"
        "from trajectory_digests import digests\n"
        "print(json.dumps(digests()))\n"
    )
    env = {**os.environ, "MARL_NO_HELPER": "1", "PYTHONPATH": str(ROOT)}
    result = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    replayed = json.loads(result.stdout.strip().splitlines()[-1])
    assert {name: trajectory for name, (trajectory, _, _) in replayed.items()} == TRAJECTORIES
    assert {name: infos for name, (_, infos, _) in replayed.items() if infos is not None} == INFOS
    assert {name: frames for name, (_, _, frames) in replayed.items() if frames is not None} == FRAMES


def _crowd(record_contacts: bool) -> tuple[np.ndarray, np.ndarray]:
    """Four agents driven into a wall and into each other; their collision counters and positions."""
    plan = floorplan.parse(["......", "..#...", "......"])
    arena = Arena(plan, dt=0.03, record_contacts=record_contacts)
    for cell in [(0, 0), (0, 1), (2, 2), (1, 4)]:
        arena.add_agent(floorplan.cell_centre(cell), AgentSpec())
    for target in ([[2.5, 1.5], [0.5, 0.5], [2.5, 0.5], [2.5, 1.5]], [[0.5, 2.5], [5.5, 0.5], [2.5, 2.5], [0.5, 0.5]]) * 3:
        arena.drive_to(np.array(target))
        arena.step(20)
    return arena.collisions_begun.copy(), arena.positions()


def test_compiled_collision_counters_count_what_the_python_callbacks_count():
    if not chipmunk_helper.available():
        pytest.skip(f"no helper: {chipmunk_helper.why_unavailable()}")
    compiled, compiled_positions = _crowd(record_contacts=False)  # counted in C
    python, python_positions = _crowd(record_contacts=True)  # pymunk's Python callbacks (they keep contact points)
    assert compiled.sum() >= 8, "the scenario must make agents hit walls and each other"
    np.testing.assert_array_equal(compiled, python)
    np.testing.assert_array_equal(compiled_positions, python_positions)


def test_the_batch_physics_plays_the_arena_apis_trajectory_to_the_bit():
    runs = {}
    for compiled in (True, False):
        vec = warehouse_v0.vector_env(num_envs=3, layout="garment", n_robots=6, max_cycles=40)
        fleet = vec.envs[0]._batch
        fleet.physics.compiled = compiled and chipmunk_helper.available()
        vec.reset(seed=11)
        rng = np.random.default_rng(11)
        trace = [vec.step(rng.integers(0, 5, vec.num_envs))[:2] for _ in range(60)]  # an autoreset at step 40
        runs[compiled] = (trace, fleet.positions.copy(), fleet.collisions.copy())
    (fast, fast_positions, fast_collisions), (reference, positions, collisions) = runs[True], runs[False]
    np.testing.assert_array_equal(fast_positions, positions)
    np.testing.assert_array_equal(fast_collisions, collisions)
    for (obs, rewards), (obs_ref, rewards_ref) in zip(fast, reference):
        np.testing.assert_array_equal(obs, obs_ref)
        np.testing.assert_array_equal(rewards, rewards_ref)


def test_count_collisions_into_takes_only_a_matching_int64_row():
    arena = Arena(floorplan.parse(["...."]), dt=0.03)
    for cell in [(0, 0), (0, 2)]:
        arena.add_agent(floorplan.cell_centre(cell), AgentSpec())
    with pytest.raises(ValueError, match=r"out: must be a contiguous int64 array of shape \(2,\)"):
        arena.count_collisions_into(np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError, match="out: must be a contiguous int64 array"):
        arena.count_collisions_into(np.zeros(2))
    shared = np.zeros(5, dtype=np.int64)
    arena.count_collisions_into(shared[1:3])
    arena.drive_to(np.array([[1.5, 0.5], [1.5, 0.5]]))  # into each other
    arena.step(30)
    assert shared[1] == shared[2] >= 1 and shared[0] == shared[3] == shared[4] == 0
    assert arena.collisions_begun is not None and arena.collisions_begun.base is shared


def _steps(env, rng, n):
    out = []
    for _ in range(n):
        actions = {agent: int(rng.integers(5)) for agent in env.agents}
        observations, rewards, *_ = env.step(actions)
        out.append((np.stack([observations[a] for a in env.possible_agents]), rewards))
    return out


@pytest.mark.parametrize("when", ["before reset", "mid-episode"])
def test_a_pickled_env_plays_on_as_the_original(when):
    """SuperSuit's concat_vec_envs and multiprocessing copy envs by pickling: the compiled
    helper's pointers and counters are made anew in the copy, which plays the same episode."""
    import pickle

    env = warehouse_v0.parallel_env(layout="garment", n_robots=4)
    if when == "before reset":
        copy = pickle.loads(pickle.dumps(env))
        env.reset(seed=3), copy.reset(seed=3)
    else:
        env.reset(seed=3)
        _steps(env, np.random.default_rng(1), 30)
        copy = pickle.loads(pickle.dumps(env))
    original, copied = _steps(env, np.random.default_rng(0), 80), _steps(copy, np.random.default_rng(0), 80)
    for (obs, rewards), (obs_copy, rewards_copy) in zip(original, copied):
        np.testing.assert_array_equal(obs, obs_copy)
        assert rewards == rewards_copy
    assert env.kpis() == copy.kpis() and env.kpis()["collisions"] > 0


def test_supersuits_stack_of_warehouses_steps():
    supersuit = pytest.importorskip("supersuit")
    vec = supersuit.concat_vec_envs_v1(supersuit.pettingzoo_env_to_vec_env_v1(warehouse_v0.parallel_env(n_robots=4)), 2, num_cpus=0)
    vec.reset(seed=0)
    for _ in range(5):
        observations, rewards, *_ = vec.step(np.zeros(8, dtype=np.int64))
    assert observations.shape[0] == 8 and np.all(np.isfinite(rewards))
