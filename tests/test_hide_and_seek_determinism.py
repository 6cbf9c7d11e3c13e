"""Same seed + same actions -> bit-identical hide_and_seek_v0 trajectories over many steps; other seeds differ.

PettingZoo 1.27's ``parallel_seed_test`` compares one step only, so this is our own.
"""

import numpy as np
import pytest

from envs import hide_and_seek_v0


def rollout(seed: int, layout: str, steps: int = 120):
    env = hide_and_seek_v0.parallel_env(layout=layout, max_cycles=steps, prep_fraction=0.25)
    obs, infos = env.reset(seed=seed)
    actions_rng = np.random.default_rng(1234)  # the same action sequence for every env seed
    trace = [(obs, infos)]
    while env.agents:
        actions = {a: actions_rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents}
        trace.append(env.step(actions))
    return trace, env


def assert_identical(a, b):
    assert len(a) == len(b)
    for step_a, step_b in zip(a, b):
        assert len(step_a) == len(step_b)
        for part_a, part_b in zip(step_a, step_b):
            assert part_a.keys() == part_b.keys()
            for agent in part_a:
                va, vb = part_a[agent], part_b[agent]
                if isinstance(va, np.ndarray):
                    assert va.dtype == vb.dtype and va.tobytes() == vb.tobytes()
                else:
                    assert va == vb


@pytest.mark.parametrize("layout", ["quadrant", "rooms"])
def test_same_seed_same_actions_identical_for_120_steps(layout):
    (a, env_a), (b, env_b) = rollout(7, layout), rollout(7, layout)
    assert len(a) == 121
    assert_identical(a, b)
    assert env_a.plan.rows == env_b.plan.rows
    # The run really did something: every agent moved, and play followed preparation.
    start, end = a[0][0], a[-1][0]
    assert all(np.abs(start[agent][3:5] - end[agent][3:5]).max() > 0.01 for agent in start)
    assert a[-1][4]["hider_0"]["play_steps"] == 90


def test_a_second_reset_with_the_seed_replays_the_episode():
    env = hide_and_seek_v0.parallel_env(max_cycles=30)
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=3)
        rng = np.random.default_rng(0)
        frames = [obs["seeker_1"]]
        while env.agents:
            frames.append(env.step({a: rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents})[0]["seeker_1"])
        runs.append(np.stack(frames))
    assert runs[0].tobytes() == runs[1].tobytes()


@pytest.mark.parametrize("layout", ["quadrant", "rooms"])
def test_different_seeds_differ(layout):
    (a, _), (b, _) = rollout(7, layout, steps=30), rollout(8, layout, steps=30)
    obs_a = np.stack([step[0]["hider_0"] for step in a])
    obs_b = np.stack([step[0]["hider_0"] for step in b])
    assert not np.array_equal(obs_a, obs_b)


def test_rooms_layout_is_redrawn_per_seed_with_the_same_size_and_free_cells():
    env = hide_and_seek_v0.parallel_env(layout="rooms")
    plans = []
    for seed in range(6):
        env.reset(seed=seed)
        plans.append(env.plan)
    assert len({p.rows for p in plans}) > 1
    assert {(p.width, p.height, len(p.free_cells)) for p in plans} == {(14, 14, 14 * 14 - 27 + 4)}
