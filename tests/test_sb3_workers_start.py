"""How SubprocSB3VectorEnv starts its workers: from a fork server, never as forks of the training process
(a fork would copy the trainer's threads, torch's among them, and any lock one of them holds)."""

import os
from functools import partial
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from envs import warehouse_v0  # noqa: E402
from policies.sb3_vec_env import SubprocSB3VectorEnv  # noqa: E402

KWARGS = {"layout": "tiny", "n_robots": 2, "max_cycles": 6}


def recording_venv(folder: str, n: int):
    """make_venv for the workers: a vector env of n arenas, after leaving a file named by this process's
    id that holds its parent's."""
    Path(folder, str(os.getpid())).write_text(str(os.getppid()))
    return warehouse_v0.vector_env(num_envs=n, **KWARGS)


def test_workers_are_not_forks_of_the_process_that_builds_them(tmp_path):
    vec = SubprocSB3VectorEnv(partial(recording_venv, str(tmp_path)), num_arenas=2, workers=1)
    try:
        vec.seed(0)
        assert vec.reset().shape[0] == vec.num_envs == 4  # (the worker has built its env by now)
        parents = {int(p.name): int(p.read_text()) for p in tmp_path.iterdir()}
        assert sorted(parents) == sorted(process.pid for process in vec.processes)
        assert os.getpid() not in parents.values()  # their parent is the fork server
        vec.step_async(np.zeros(vec.num_envs, dtype=np.int64))
        assert vec.step_wait()[0].shape[0] == 4
    finally:
        vec.close()
