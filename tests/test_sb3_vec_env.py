"""The SB3 adapter of the batched vector envs, in one process and spread over worker processes."""

from functools import partial

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from envs import warehouse_v0  # noqa: E402
from policies.sb3_vec_env import SB3VectorEnv, SubprocSB3VectorEnv  # noqa: E402

KWARGS = {"layout": "tiny", "n_robots": 2, "max_cycles": 6}


def _play(vec, steps=14, seed=5):
    vec.seed(seed)
    frames = [vec.reset()]
    rng = np.random.default_rng(0)
    ends = []
    for _ in range(steps):
        vec.step_async(rng.integers(0, 5, vec.num_envs))
        obs, rewards, dones, infos = vec.step_wait()
        frames.append(obs)
        ends.append((dones.copy(), [i.get("terminal_observation") for i in infos], [i.get("TimeLimit.truncated") for i in infos]))
    vec.close()
    return frames, ends


def test_the_adapter_gives_sb3s_view_of_an_episode_end():
    frames, ends = _play(SB3VectorEnv(warehouse_v0.vector_env(num_envs=2, **KWARGS)))
    dones, terminal, truncated = ends[KWARGS["max_cycles"] - 1]
    assert dones.all() and all(t is True for t in truncated)  # a time limit: truncated, and SB3 is told so
    assert all(obs is not None and obs.shape == frames[0].shape[1:] for obs in terminal)
    assert not ends[0][0].any() and all(t is None for t in ends[0][1])


def test_worker_processes_play_the_same_slots_and_trajectories_as_one_process():
    one, _ = _play(SB3VectorEnv(warehouse_v0.vector_env(num_envs=4, **KWARGS)))
    spread, _ = _play(SubprocSB3VectorEnv(partial(warehouse_v0.vector_env, **KWARGS), num_arenas=4, workers=2))
    assert all(a.tobytes() == b.tobytes() for a, b in zip(one, spread))


def test_workers_must_divide_the_arenas():
    with pytest.raises(ValueError, match="workers: must divide the 4 arenas evenly"):
        SubprocSB3VectorEnv(partial(warehouse_v0.vector_env, **KWARGS), num_arenas=4, workers=3)


def test_sb3_trains_on_the_one_line_factory_which_sets_one_torch_thread_and_says_so_once(capsys):
    import torch
    from stable_baselines3 import PPO

    import policies.sb3_vec_env as adapter
    from envs import hide_and_seek_v1

    before = torch.get_num_threads()
    told = adapter._told_threads
    try:
        torch.set_num_threads(2)
        adapter._told_threads = False
        model = PPO("MlpPolicy", adapter.sb3_vec_env(warehouse_v0.vector_env(num_envs=2, **KWARGS)), n_steps=8, batch_size=16, seed=0)
        assert torch.get_num_threads() == 1
        torch.set_num_threads(2)
        adapter.sb3_vec_env(hide_and_seek_v1.vector_env(num_envs=1, max_cycles=10))  # a second time: set, not said again
        assert torch.get_num_threads() == 1
        err = capsys.readouterr().err
        assert err.count("marl-arena: torch set to 1 thread (it had 2)") == 1 and "torch_threads=None" in err
        model.learn(32)
        assert model.num_timesteps == 32
        torch.set_num_threads(2)
        adapter.sb3_vec_env(warehouse_v0.vector_env(num_envs=1, **KWARGS), torch_threads=None)
        assert torch.get_num_threads() == 2  # None leaves torch as it is
    finally:
        torch.set_num_threads(before)
        adapter._told_threads = told


@pytest.mark.parametrize("bad, message", [
    (lambda: warehouse_v0.parallel_env(**KWARGS), "vector_env: must be a gymnasium VectorEnv with same-step autoreset"),
    (lambda: warehouse_v0.vector_env(num_envs=1, **KWARGS), None),
])
def test_the_factory_refuses_what_is_not_a_batched_env_and_bad_thread_counts(bad, message):
    from policies.sb3_vec_env import sb3_vec_env

    if message:
        with pytest.raises(ValueError, match=message):
            sb3_vec_env(bad())
    else:
        with pytest.raises(ValueError, match=r"torch_threads: must be an integer >= 1 or None, got 0"):
            sb3_vec_env(bad(), torch_threads=0)
