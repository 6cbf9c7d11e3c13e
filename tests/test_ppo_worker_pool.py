"""make_vec_env with workers: the batched vector env the caller names is the one the worker processes
step, so two workers give exactly the slots, seeds and trajectories of one process."""

from __future__ import annotations

import multiprocessing
from functools import partial

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from envs import warehouse_v0  # noqa: E402
from policies.ppo import make_vec_env  # noqa: E402
from policies.sb3_vec_env import SB3VectorEnv, SubprocSB3VectorEnv  # noqa: E402

ENV = {"layout": "tiny", "n_robots": 2, "max_cycles": 4, "shaping": 0.05}


def play(vec, steps=3):
    """The first observations, then each step's observations, rewards and dones under fixed actions."""
    out = [vec.reset()]
    for k in range(steps):
        vec.step_async(np.full(vec.num_envs, (k % 4) + 1, dtype=np.int64))
        obs, rewards, dones, _ = vec.step_wait()
        out += [obs, rewards, dones]
    return out


def test_two_workers_step_the_named_vector_env_as_one_process_does():
    env_fn, vector_env_fn = partial(warehouse_v0.parallel_env, **ENV), partial(warehouse_v0.vector_env, **ENV)
    children = set(multiprocessing.active_children())
    pooled = make_vec_env(env_fn, 2, 5, vector_env_fn, workers=2)
    try:
        assert type(pooled.venv) is SubprocSB3VectorEnv and pooled.num_envs == 2 * 2
        assert len(set(multiprocessing.active_children()) - children) == 2  # one process per worker
        spread = play(pooled)
    finally:
        pooled.close()
    alone = make_vec_env(env_fn, 2, 5, vector_env_fn)
    assert type(alone.venv) is SB3VectorEnv
    together = play(alone)
    alone.close()
    assert len(spread) == len(together)
    for a, b in zip(spread, together):
        np.testing.assert_array_equal(a, b)
