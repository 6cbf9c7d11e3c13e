"""The SB3 adapter's plumbing that SB3 calls around training (attributes, methods, wrappers), its default of
reporting a time limit as a truncation, and the type it names when handed something else."""

from functools import partial

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from envs import warehouse_v0  # noqa: E402
from policies.sb3_vec_env import SB3VectorEnv, SubprocSB3VectorEnv, sb3_vec_env  # noqa: E402

KWARGS = {"layout": "tiny", "n_robots": 2, "max_cycles": 3}


def test_attributes_and_methods_reach_the_vector_env_once_and_answer_per_slot():
    vec = SB3VectorEnv(warehouse_v0.vector_env(num_envs=2, **KWARGS))
    calls = []
    vec.venv.probe = lambda *args, **kwargs: calls.append((args, kwargs)) or "answer"
    assert vec.env_method("probe", 1, 2, key=3) == ["answer"] * vec.num_envs
    assert vec.env_method("probe", indices=[0]) == ["answer"] and vec.env_method("probe", indices=1) == ["answer"]
    assert calls == [((1, 2), {"key": 3}), ((), {}), ((), {})]  # one call for the batch, with the arguments
    vec.set_attr("custom", 7)
    assert vec.venv.custom == 7 and vec.get_attr("custom") == [7] * vec.num_envs
    assert vec.env_is_wrapped(object) == [False] * vec.num_envs and vec.env_is_wrapped(object, indices=[1]) == [False]
    vec.close()


def test_a_time_limit_is_a_truncation_by_default():
    vec = sb3_vec_env(warehouse_v0.vector_env(num_envs=2, **KWARGS), torch_threads=None)
    vec.seed(1)
    vec.reset()
    for _ in range(KWARGS["max_cycles"]):
        vec.step_async(np.zeros(vec.num_envs, dtype=np.int64))
        _, _, dones, infos = vec.step_wait()
    assert dones.all() and all(info.get("TimeLimit.truncated") is True for info in infos)
    vec.close()


@pytest.mark.parametrize("bad", [lambda: warehouse_v0.parallel_env(**KWARGS), lambda: None], ids=["parallel env", "None"])
def test_something_else_is_refused_by_its_type(bad):
    thing = bad()
    with pytest.raises(ValueError) as error:
        sb3_vec_env(thing, torch_threads=None)
    assert f"got {type(thing).__name__} (a PettingZoo env trains through SuperSuit or SharedPPO)" in str(error.value)


def test_worker_processes_refuse_what_cannot_cross_to_them():
    vec = SubprocSB3VectorEnv(partial(warehouse_v0.vector_env, **KWARGS), num_arenas=2, workers=2)
    try:
        assert vec.env_is_wrapped(object) == [False] * vec.num_envs and vec.env_is_wrapped(object, indices=[0, 2]) == [False] * 2
        with pytest.raises(AttributeError, match=r"^probe: not callable across worker processes$"):
            vec.env_method("probe")
        with pytest.raises(AttributeError, match=r"^custom: not settable across worker processes$"):
            vec.set_attr("custom", 1)
        vec.seed(3)
        first = vec.reset()
        vec.step_async(np.zeros(vec.num_envs, dtype=np.int64))
        obs, rewards, dones, _ = vec.step_wait()
        assert first.shape == obs.shape == (vec.num_envs, *vec.observation_space.shape) and rewards.shape == (vec.num_envs,)
    finally:
        vec.close()
