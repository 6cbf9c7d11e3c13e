"""Same seed + same actions -> bit-identical trajectories over many steps; other seeds differ.

PettingZoo 1.27's ``parallel_seed_test`` compares one step only, so this is our own.
"""

import numpy as np
import pytest

from envs import warehouse_v0


def rollout(seed: int, steps: int = 300, **kwargs):
    env = warehouse_v0.parallel_env(layout="garment", n_robots=6, max_cycles=steps, **kwargs)
    obs, infos = env.reset(seed=seed)
    actions_rng = np.random.default_rng(1234)  # the same action sequence for every env seed
    trace = [(obs, infos)]
    while env.agents:
        if env.config.continuous:
            actions = {a: actions_rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        else:
            actions = {a: int(actions_rng.integers(5)) for a in env.agents}
        trace.append(env.step(actions))
    return trace


def assert_identical(a, b):
    assert len(a) == len(b)
    for step_a, step_b in zip(a, b):
        for part_a, part_b in zip(step_a, step_b):
            assert part_a.keys() == part_b.keys()
            for agent in part_a:
                va, vb = part_a[agent], part_b[agent]
                if isinstance(va, np.ndarray):
                    assert va.tobytes() == vb.tobytes()
                else:
                    assert va == vb


@pytest.mark.parametrize("continuous", [False, True])
def test_same_seed_same_actions_identical_for_300_steps(continuous):
    assert_identical(rollout(11, continuous=continuous), rollout(11, continuous=continuous))


def test_different_seeds_differ():
    a, b = rollout(11), rollout(12)
    obs_a = np.stack([step[0]["robot_0"] for step in a])
    obs_b = np.stack([step[0]["robot_0"] for step in b])
    assert not np.array_equal(obs_a, obs_b)


def test_reset_with_the_same_seed_replays_after_other_episodes():
    env = warehouse_v0.parallel_env(layout="garment", n_robots=4, max_cycles=50)
    first, _ = env.reset(seed=5)
    env.step({a: 1 for a in env.agents})
    env.reset(seed=99)
    again, _ = env.reset(seed=5)
    assert all(first[a].tobytes() == again[a].tobytes() for a in first)
