"""SharedPPO's model: the vector env it steps (seeded at its first reset, in worker processes only with a
batched vector env), the network its config names, its files (save writes exactly the path given; a loaded
model acts as the saved one and, given an env, trains on), and the committed state-critic policy, whose
actor reads only the observation."""

from __future__ import annotations

import multiprocessing
from functools import partial
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from envs import hide_and_seek_v1, warehouse_v0  # noqa: E402
from policies.ppo import PPOConfig, SharedPPO, make_vec_env  # noqa: E402
from policies.sb3_vec_env import SB3VectorEnv  # noqa: E402

ENV = {"layout": "tiny", "n_robots": 2, "max_cycles": 8, "shaping": 0.05}
CONFIG = PPOConfig(n_envs=2, n_steps=8, batch_size=32, n_epochs=1, net_arch=(8,))
ROLLOUT = 8 * 2 * 2  # n_steps x arenas x robots
STATE_CRITIC = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "emergence" / "policy.zip"


def weights(policy) -> np.ndarray:
    return np.concatenate([p.detach().numpy().ravel() for p in policy.model.policy.parameters()])


@pytest.mark.parametrize("batched", [False, True], ids=["supersuit", "vector_env"])
def test_the_vector_env_is_seeded_at_its_first_reset_only(batched, recwarn):
    vector_env_fn = partial(warehouse_v0.vector_env, **ENV) if batched else None
    children = set(multiprocessing.active_children())
    make = partial(make_vec_env, partial(warehouse_v0.parallel_env, **ENV), 2, vector_env_fn=vector_env_fn)
    vec = make(seed=3)
    first = vec.reset()
    np.testing.assert_array_equal(make(seed=3).reset(), first)
    assert not np.array_equal(make(seed=4).reset(), first)
    assert not np.array_equal(vec.reset(), first)  # a later reset starts unseeded episodes: the seed is not replayed
    assert vec.num_envs == 2 * 2 and vec.render_mode is None
    assert set(multiprocessing.active_children()) <= children  # every arena stepped in this process
    assert not [w for w in recwarn if "render_mode" in str(w.message)]  # (SuperSuit cannot tell its render_mode)


def test_workers_need_a_batched_vector_env_and_reach_its_worker_pool(trained):
    env_fn, vector_env_fn = partial(warehouse_v0.parallel_env, **ENV), partial(warehouse_v0.vector_env, **ENV)
    with pytest.raises(ValueError) as error:
        make_vec_env(env_fn, 2, 0, workers=2)
    assert str(error.value) == "workers: more than one worker needs an env with a batched vector env (vector_env)"
    # Worker counts the pool refuses before it starts a process: the count given is the count it gets.
    for build in (partial(make_vec_env, env_fn, 2, 0, vector_env_fn),
                  partial(SharedPPO.create, env_fn, CONFIG, vector_env_fn=vector_env_fn),
                  partial(SharedPPO.load, trained[1], env_fn, CONFIG, vector_env_fn=vector_env_fn)):  # fmt: skip
        with pytest.raises(ValueError, match=r"^workers: must lie in \[1, 2\] \(at most one per arena\), got 3$"):
            build(workers=3)
    with pytest.raises(ValueError, match=r"^workers: must divide the 3 arenas evenly, got 2$"):
        make_vec_env(env_fn, 3, 0, vector_env_fn, workers=2)


def test_create_builds_the_configs_network_seeded_in_one_quiet_thread(tmp_path, capsys):
    env_fn = partial(warehouse_v0.parallel_env, **ENV)
    torch.set_num_threads(2)
    config = PPOConfig(n_envs=2, n_steps=8, batch_size=32, n_epochs=1, net_arch=(8, 4), activation="tanh")
    policy = SharedPPO.create(env_fn, config, tensorboard_log=str(tmp_path))
    assert torch.get_num_threads() == 1  # one thread: on two shared cores two made updates many times slower
    layers = list(policy.model.policy.mlp_extractor.policy_net)
    assert [type(m).__name__ for m in layers] == ["Linear", "Tanh", "Linear", "Tanh"] and layers[2].out_features == 4
    assert (policy.model.n_steps, policy.model.batch_size, policy.model.n_epochs) == (8, 32, 1)
    np.testing.assert_array_equal(weights(SharedPPO.create(env_fn, config, seed=0)), weights(policy))  # the default seed: 0
    torch.set_num_threads(2)
    policy.learn(ROLLOUT)
    assert torch.get_num_threads() == 1 and policy.agent_steps == ROLLOUT
    policy.learn(ROLLOUT)
    assert policy.agent_steps == 2 * ROLLOUT  # each learn goes on counting
    assert [p.name for p in tmp_path.iterdir()] == ["ppo_0"]  # one TensorBoard run, named after the algorithm
    assert capsys.readouterr().out == ""  # SB3 prints nothing: the progress bar is ours


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    policy = SharedPPO.create(partial(warehouse_v0.parallel_env, **ENV), CONFIG, seed=0)
    policy.learn(ROLLOUT)
    return policy, policy.save(tmp_path_factory.mktemp("ppo") / "policy.zip")


@pytest.mark.parametrize("name", ["policy.zip", "policy", "policy.pt"])
def test_save_writes_the_path_given_and_the_loaded_model_acts_the_same(trained, tmp_path, name):
    policy, _ = trained
    assert policy.save(tmp_path / name) == tmp_path / name
    assert [p.name for p in tmp_path.iterdir()] == [name]  # no temporary file or added ".zip" left beside it
    loaded = SharedPPO.load(tmp_path / name)
    np.testing.assert_array_equal(weights(loaded), weights(policy))
    env = warehouse_v0.parallel_env(**ENV)
    observations, _ = env.reset(seed=3)
    for _ in range(4):
        actions = policy.act(observations)
        assert loaded.act(observations) == actions
        observations, *_ = env.step(actions)


def test_a_model_loaded_with_an_env_trains_on_it_reproducibly(trained):
    _, path = trained
    env_fn = partial(warehouse_v0.parallel_env, **ENV)
    runs = {}
    vector = {"vector_env_fn": partial(warehouse_v0.vector_env, **ENV)}
    for label, kwargs in {"copies": {}, "copies again": {}, "vector env": vector}.items():
        torch.set_num_threads(2)
        loaded = SharedPPO.load(path, env_fn=env_fn, config=CONFIG, **kwargs)
        assert torch.get_num_threads() == 1
        env = loaded.model.get_env()
        assert env.num_envs == CONFIG.n_envs * 2  # the config's arenas, one slot per robot
        assert (type(env.venv) is SB3VectorEnv) == ("vector_env_fn" in kwargs)  # else SuperSuit's copies of env_fn()
        start = loaded.agent_steps
        loaded.learn(ROLLOUT)
        assert loaded.agent_steps == start + ROLLOUT
        runs[label] = weights(loaded)
        env.close()
    np.testing.assert_array_equal(runs["copies"], runs["copies again"])
    assert not np.array_equal(runs["copies"], weights(SharedPPO.load(path)))
    # Other keywords go to SB3's PPO.load, which sets them on the model.
    assert SharedPPO.load(path, n_epochs=3).model.n_epochs == 3


def test_the_model_stays_on_the_cpu_where_a_gpu_is_available(trained, monkeypatch):
    """Sized for a few CPU cores (small networks, one thread): never moved to a GPU, created or loaded."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)  # as on a machine with a GPU
    env_fn = partial(warehouse_v0.parallel_env, **ENV)
    assert SharedPPO.create(env_fn, CONFIG).model.device.type == "cpu"
    assert SharedPPO.load(trained[1], env_fn=env_fn, config=CONFIG).model.device.type == "cpu"


def test_a_damaged_file_is_named_with_what_went_wrong(tmp_path):
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"garbage")
    with pytest.raises(ValueError) as error:
        SharedPPO.load(bad)
    assert str(error.value).startswith(f"policy: {str(bad)!r} is not a readable PPO model (ValueError: Error: the file ")


@pytest.fixture(scope="module")
def state_critic():
    return SharedPPO.load(STATE_CRITIC)


def test_the_state_critic_policy_acts_on_the_bare_observation(state_critic):
    """Its critic read state() beside each observation; its actor reads the observation only, so acting on
    the bare env's observations (padded) is acting on them joined with any state."""
    env = hide_and_seek_v1.parallel_env()
    observations, _ = env.reset(seed=2)
    joined = {a: np.concatenate([o, np.random.default_rng(k).uniform(-1, 1, env.state_space.shape).astype(o.dtype)])
              for k, (a, o) in enumerate(observations.items())}  # fmt: skip
    for deterministic in (True, False):
        torch.manual_seed(5)
        bare = state_critic.act(observations, deterministic=deterministic)
        torch.manual_seed(5)
        full = state_critic.act(joined, deterministic=deterministic)
        assert list(bare) == env.possible_agents and all(env.action_space(a).contains(bare[a]) for a in bare)
        assert {a: x.tolist() for a, x in bare.items()} == {a: x.tolist() for a, x in full.items()}
    greedy = state_critic.act(observations)
    assert len({tuple(x) for x in greedy.values()}) > 1  # (the agents' own observations, in order)


def test_the_state_critic_policy_fits_an_env_with_its_observation_and_state(state_critic):
    size = state_critic.model.policy.actor_input_size
    state_size = state_critic.model.observation_space.shape[0] - size
    assert state_critic.mismatch(hide_and_seek_v1.parallel_env()) is None
    other = hide_and_seek_v1.parallel_env(n_boxes=3)
    message = f"the policy's critic read a state of {state_size} numbers, the env's state is"
    assert state_critic.mismatch(other) == f"{message} {other.state_space}"
    assert state_critic.mismatch(warehouse_v0.parallel_env()) == f"{message} None"  # an env without a state
