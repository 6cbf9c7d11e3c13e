"""Tests for one-line bugs the suite let through (issue 12: 6 of 25 planted bugs went unnoticed).

Each test names the bug it catches: the fleet factor of the upper reference, ``--agent-id``
end to end, IQL resumes replaying the first seeds or differing from each other, the
discount in a one-step backup, exploration strategies (PPO's sampling and learning: test_ppo.py).
"""

import json
import shutil

import numpy as np
import pytest
import scipy.sparse as sp

from envs import warehouse_v0
from envs.warehouse.mdp import upper_reference
from marl.app.cli import main
from marl.mdp import MDP, q_values
from marl.runs import RunDir
from policies.iql import IndependentQ, IQLConfig, IQLLearner
from policies.ppo import SharedPPO
from policies.training import Curve, TrainSpec

TINY = ["--layout", "tiny", "--max-cycles", "100", "--no-progress", "--eval-episodes", "1", "--gif-steps", "2"]


# --- the upper reference of a fleet ------------------------------------------------------------


def test_the_upper_reference_of_a_fleet_is_robots_times_one_robot():
    # Without slip one robot on tiny delivers at steps 5, 11, 17, ...: 16 times in 100 steps.
    one = upper_reference({"layout": "tiny", "n_robots": 1, "max_cycles": 100, "slip": 0.0})
    assert one["deliveries_per_episode"] == pytest.approx(16.0, abs=1e-6)
    for n in (2, 3, 7):
        fleet = upper_reference({"layout": "tiny", "n_robots": n, "max_cycles": 100, "slip": 0.0})
        assert fleet["single_robot_deliveries_per_episode"] == pytest.approx(16.0, abs=1e-6)
        assert fleet["deliveries_per_episode"] == pytest.approx(16.0 * n, abs=1e-6)
    # No n_robots given: the env's default fleet (4 robots).
    assert upper_reference({"layout": "tiny", "max_cycles": 100, "slip": 0.0})["deliveries_per_episode"] == pytest.approx(64.0, abs=1e-6)


# --- marl train --agent-id end to end ----------------------------------------------------------


def test_train_with_agent_id_records_it_and_widens_the_policy_input(tmp_path, capsys):
    out = tmp_path / "run"
    status = main(["train", "warehouse", "--algo", "ppo", "--steps", "1000", "--out", str(out), "--robots", "2", "--agent-id", *TINY])
    assert status == 0, capsys.readouterr().err
    assert json.loads((out / "run.json").read_text())["spec"]["env_kwargs"]["agent_id"] is True
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2)  # the same env without ids
    policy = SharedPPO.load(out / "policy.zip")
    assert policy.model.observation_space.shape == (env.obs_size + 2,)
    first_layer = next(iter(policy.model.policy.mlp_extractor.policy_net.parameters()))
    assert first_layer.shape[1] == env.obs_size + 2


# --- IQL resumes -------------------------------------------------------------------------------


def test_a_resumed_iql_run_does_not_replay_the_first_seeds(tmp_path):
    spec = TrainSpec(env="warehouse", env_kwargs={"layout": "tiny", "n_robots": 1, "max_cycles": 50}, algo="iql", seed=3, steps=600)
    run = RunDir(tmp_path)
    seeds = []

    def spy(learner):
        reset = learner.env.reset

        def recording_reset(seed=None, options=None):
            seeds.append(seed)
            return reset(seed=seed, options=options)

        learner.env.reset = recording_reset
        return learner

    fresh = spy(IQLLearner(spec, run, None))
    fresh.train_chunk(300, Curve("warehouse"), _Bar())
    fresh.policy.save(tmp_path / "ckpt.zip")
    assert seeds[0] == 3 and all(s is None for s in seeds[1:])  # one seeded reset, then the stream runs on
    seeds.clear()
    resumed = spy(IQLLearner(spec, run, tmp_path / "ckpt.zip"))
    resumed.train_chunk(300, Curve("warehouse"), _Bar())
    assert seeds[0] == 3 + 300  # a seed of its own, from the steps done: not the first episode's again
    assert all(s is None for s in seeds[1:])


class _Bar:
    def update(self, n):
        pass

    def set_postfix(self, *args, **kwargs):
        pass


def test_two_resumes_from_one_checkpoint_give_identical_metrics(tmp_path, capsys):
    base = tmp_path / "base"
    assert main(["train", "warehouse", "--algo", "iql", "--steps", "800", "--checkpoint-every", "400", "--out", str(base), "--robots", "1", *TINY]) == 0
    metrics = []
    for name in ("a", "b"):
        folder = shutil.copytree(base, tmp_path / name)
        assert main(["train", "warehouse", "--out", str(folder), "--resume", "--steps", "1600", "--no-progress"]) == 0
        data = json.loads((folder / "metrics.json").read_text())
        metrics.append({k: v for k, v in data.items() if k not in ("train_seconds", "train_cpu_seconds", "agent_steps_per_second")})
    capsys.readouterr()
    assert metrics[0]["agent_steps"] == 1600 and metrics[0]["resumed_from_agent_steps"] == 800
    assert metrics[0] == metrics[1]
    assert (tmp_path / "a" / "policy.zip").read_bytes() != b""


# --- a one-step backup discounts ------------------------------------------------------------------


def test_q_values_discount_the_next_state_value():
    # s0: a0 -> s1 (reward 1), a1 -> s0 or s1 (1/2 each, reward 0); s1 absorbing, reward 2.
    P = np.array([[0, 1], [0.5, 0.5], [0, 1], [0, 1]], dtype=float)
    mdp = MDP(sp.csr_array(P), np.array([[1.0, 0.0], [2.0, 2.0]]), 0.9)
    V = np.array([3.0, 20.0])
    Q = q_values(mdp, V)
    np.testing.assert_allclose(Q, [[1 + 0.9 * 20, 0.9 * (0.5 * 3 + 0.5 * 20)], [2 + 0.9 * 20, 2 + 0.9 * 20]], atol=1e-12)


# --- exploration strategies do what they say ------------------------------------------------------


def test_each_exploration_strategy_does_what_it_says():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1, max_cycles=50)
    counts, tables = {}, {}
    for exploration in ("epsilon", "optimistic", "ucb"):
        learner = IndependentQ.for_env(env, IQLConfig(exploration=exploration, epsilon_decay_steps=10**6), seed=0)
        learner.learn(env, 300, seed=0, progress=False)
        counts[exploration], tables[exploration] = learner.counts[0], learner.q[0]
    # UCB tries every action of a state before repeating any.
    c = counts["ucb"]
    visited = c.sum(axis=1) >= 5
    assert visited.sum() >= 10 and np.all(c[visited].min(axis=1) >= 1)
    # Optimistic starts: untried actions keep their optimistic value, so they look best until
    # tried (only a delivery's reward can beat them): states seen 5 times tried most actions.
    c, q = counts["optimistic"], tables["optimistic"]
    assert np.all(q[c == 0] == IQLConfig().optimistic_value) and np.all(q[c > 0] < IQLConfig().optimistic_value + 1.0)
    visited = c.sum(axis=1) >= 5
    assert visited.sum() >= 10 and np.mean((c[visited] > 0).sum(axis=1)) >= 4.0
    # Epsilon-greedy at epsilon ~ 1 picks actions uniformly at random, whatever the values.
    shares = counts["epsilon"].sum(axis=0) / counts["epsilon"].sum()
    assert np.all(np.abs(shares - 0.2) < 0.07), shares
    assert not np.array_equal(counts["epsilon"], counts["ucb"])
