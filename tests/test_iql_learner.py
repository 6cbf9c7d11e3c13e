"""IQLLearner (what ``marl train --algo iql`` runs) and IndependentQ's edges: the epsilon schedule, the
progress bar of ``learn``, a chunk learned in pieces (whole vector steps, the bar moved every 2,000
agent-steps) exactly as one call learns it, the curve in TensorBoard, an env without a batched vector
env with its training overrides, episodes on another env, the policy file, and mismatch's messages.
"""

from __future__ import annotations

import io
import json
import threading
import warnings
import zipfile

import numpy as np
import pytest
from gymnasium import spaces

from envs import hide_and_seek_v0, registry, warehouse_v0
from envs.warehouse.warehouse import WarehouseEnv
from marl.runs import RunDir
from policies.iql import IndependentQ, IQLConfig, IQLLearner
from policies.training import Curve, TrainSpec

TINY = {"layout": "tiny", "n_robots": 1, "max_cycles": 50}
TWO = {**TINY, "n_robots": 2}


class Bar:
    def __init__(self):
        self.updates, self.postfixes = [], []

    def update(self, n=1):
        self.updates.append(n)

    def set_postfix(self, *args, **kwargs):
        self.postfixes.append(args)


def test_epsilon_falls_linearly_from_its_start_to_its_end_then_stays():
    config = IQLConfig(epsilon_start=0.9, epsilon_end=0.1, epsilon_decay_steps=100)
    assert [config.epsilon(s) for s in (0, 25, 50, 100, 101, 400)] == pytest.approx([0.9, 0.7, 0.5, 0.1, 0.1, 0.1])


RANGES = [("alpha", 1e-9, 1), ("gamma", 0, 1), ("epsilon_start", 0, 1), ("epsilon_end", 0, 1)]


@pytest.mark.parametrize("name, low, high", RANGES)
def test_rates_lie_in_their_ranges_ends_included(name, low, high):
    assert getattr(IQLConfig(**{name: low}), name) == low and getattr(IQLConfig(**{name: high}), name) == high
    for bad in (low / 2 if low else -1e-9, high * 1.01):
        with pytest.raises(ValueError) as error:
            IQLConfig(**{name: bad})
        assert str(error.value) == f"{name}: must lie in [{low}, {high}], got {bad!r}"


@pytest.mark.parametrize("power, fits", [(0.5, False), (0.500001, True), (1.0, True), (1.000001, False), (1.5, False)])
def test_alpha_power_lies_in_its_half_open_range(power, fits):
    if fits:
        assert IQLConfig(alpha_power=power).alpha_power == power
    else:
        with pytest.raises(ValueError) as error:
            IQLConfig(alpha_power=power)
        assert str(error.value) == f"alpha_power: must lie in (0.5, 1], got {power!r}"


def test_arenas_are_a_positive_count_and_the_ucb_width_positive():
    assert IQLConfig(n_envs=1).n_envs == 1 and IQLConfig(ucb_c=1e-9).ucb_c == 1e-9
    for bad in (0, 2.0):
        with pytest.raises(ValueError) as error:
            IQLConfig(n_envs=bad)
        assert str(error.value) == f"n_envs: must be an integer >= 1, got {bad!r}"
    with pytest.raises(ValueError) as error:
        IQLConfig(ucb_c=0)
    assert str(error.value) == "ucb_c: must be > 0, got 0"


def test_a_new_learner_starts_from_its_initial_table_and_seed():
    env = warehouse_v0.parallel_env(**TINY)
    for exploration in ("epsilon", "ucb"):
        assert not IndependentQ.for_env(env, IQLConfig(exploration=exploration)).q.any()  # zeros
    optimistic = IndependentQ.for_env(env, IQLConfig(exploration="optimistic", optimistic_value=2))  # (an int)
    assert np.all(optimistic.q == 2.0)
    optimistic.learn(env, 200, seed=0, progress=False)  # learns in floats from an integer start value
    assert np.any((optimistic.q != 2.0) & (optimistic.q != np.round(optimistic.q)))
    # The default seed is 0, built for the env or by hand.
    observations, _ = env.reset(seed=0)
    streams = [IndependentQ.for_env(env), IndependentQ.for_env(env, seed=0),
               IndependentQ(env.possible_agents, optimistic.encoder, env.action_space("robot_0").n)]  # fmt: skip
    draws = [[p.act(observations, deterministic=False) for _ in range(30)] for p in streams]
    assert draws[0] == draws[1] == draws[2] and len({a["robot_0"] for a in draws[0]}) > 1
    # The encoder's own options are the ones asked for.
    assert IndependentQ.for_env(env, occupancy_bits=True).encoder.n_states == 16 * IndependentQ.for_env(env).encoder.n_states


class ContinuousEnv(WarehouseEnv):
    """The warehouse with continuous actions, which a table cannot hold."""

    def action_space(self, agent):
        return spaces.Box(-1.0, 1.0, (2,))


def test_a_learner_for_continuous_actions_is_refused_naming_the_space():
    with pytest.raises(ValueError) as error:
        IndependentQ.for_env(ContinuousEnv(**TINY))
    assert str(error.value) == f"env: IndependentQ needs Discrete or MultiDiscrete actions, the env has {spaces.Box(-1.0, 1.0, (2,))}"


def test_learn_shows_its_bar_in_agent_steps_unless_told_not_to(capsys):
    env = warehouse_v0.parallel_env(**{**TINY, "max_cycles": 20})
    learner = IndependentQ.for_env(env, seed=0)
    records = learner.learn(env, 30, seed=0)  # one episode of 20 steps, then 10 more
    last = capsys.readouterr().err.strip().splitlines()[-1]  # (not a terminal here: tqdm's figures as lines)
    assert len(records) == 1 and last.startswith("iql: 100% | 30/30 [")
    assert last.endswith(f"agent-step/s, ret={records[0]['episode_return']:.2f}]"), last
    learner.learn(env, 40, progress=False)
    assert capsys.readouterr().err == ""


def test_exploring_greedily_takes_each_agents_own_best_actions_ties_at_random():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2)
    learner = IndependentQ.for_env(env, IQLConfig(exploration="optimistic"), seed=0)
    observations, _ = env.reset(seed=0)
    states = learner.encoder.encode(np.stack([observations["robot_0"], observations["robot_1"]]))
    learner.q[0, states[0]] = [0.0, 1.0, 0.0, 1.0, 0.0]  # robot_0's table: actions 1 and 3 tie
    learner.q[1, states[1]] = [0.0, 0.0, 0.5, 0.0, 0.0]  # robot_1's: its best is worth less than robot_0's
    taken = [learner.act(observations, deterministic=False) for _ in range(40)]
    assert {a["robot_0"] for a in taken} == {1, 3} and {a["robot_1"] for a in taken} == {2}


def test_epsilon_greedy_flips_a_coin_and_draws_an_action_for_each_agent():
    env = hide_and_seek_v0.parallel_env(max_cycles=40)  # four agents, 108 joint actions
    observations, _ = env.reset(seed=0)
    for epsilon in (1.0, 0.5):
        learner = IndependentQ.for_env(env, IQLConfig(epsilon_start=epsilon, epsilon_end=epsilon), seed=0)
        states = learner.encoder.encode(np.stack([observations[a] for a in env.possible_agents]))
        learner.q[np.arange(4), states, 0] = 1.0  # every agent's greedy action: the first
        greedy = learner.act(observations)
        calls = [learner.act(observations, deterministic=False) for _ in range(40)]
        exploring = [sum(not np.array_equal(c[a], greedy[a]) for a in env.possible_agents) for c in calls]
        if epsilon == 1.0:  # each agent its own random action
            assert all(len({tuple(c[a]) for a in env.possible_agents}) > 1 for c in calls)
        else:  # each agent its own coin: some agents explore while others do not
            assert sum(0 < n < 4 for n in exploring) >= 20 and 1.5 <= np.mean(exploring) <= 2.5, exploring


def test_ucb_adds_each_agents_confidence_bonus_and_optimistic_is_greedy_once_all_are_tried():
    """Every action tried: UCB's bonus c * sqrt(ln N(s) / N(s, a)) from each agent's own counts, optimistic
    starts plain greedy on the values; untried actions first, without numpy's division warnings."""
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2)
    observations, _ = env.reset(seed=0)
    chosen = {}
    for exploration in ("ucb", "optimistic"):
        learner = IndependentQ.for_env(env, IQLConfig(exploration=exploration, ucb_c=0.3), seed=0)
        states = learner.encoder.encode(np.stack([observations["robot_0"], observations["robot_1"]]))
        learner.q[0, states[0]], learner.counts[0, states[0]] = [1.0, 0.5, 0, 0, 0], [1000, 1, 1000, 1000, 1000]
        learner.q[1, states[1]], learner.counts[1, states[1]] = [1.0, 0.8, 0, 0, 0], [2, 1, 2, 2, 2]
        chosen[exploration] = learner.act(observations, deterministic=False)
    # robot_0: 1 + 0.3 sqrt(ln 4001 / 1000) = 1.03 < 0.5 + 0.3 sqrt(ln 4001) = 1.36; robot_1: 1.31 > 1.25
    assert chosen == {"ucb": {"robot_0": 1, "robot_1": 0}, "optimistic": {"robot_0": 0, "robot_1": 0}}
    learner = IndependentQ.for_env(env, IQLConfig(exploration="ucb"), seed=0)
    learner.counts[1, states[1]] = [1, 1, 0, 0, 0]  # robot_1 tried two actions, robot_0 none
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        taken = [learner.act(observations, deterministic=False) for _ in range(20)]
    assert {a["robot_1"] for a in taken} == {2, 3, 4}


def test_update_batch_is_the_q_learning_step_with_its_step_size_schedule():
    """Q(s, a) += alpha (r + gamma max Q(s', .) - Q(s, a)), each transition bootstrapping from its own next
    state (none after a termination); alpha = max(alpha, N(s, a) ** -alpha_power) on the visits schedule."""
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2)
    for schedule in ("visits", "constant"):
        learner = IndependentQ.for_env(env, IQLConfig(alpha=0.1, alpha_schedule=schedule, alpha_power=0.7, gamma=0.9))
        learner.q[0, 5] = [0, 1.0, 0, 0, 0]
        learner.q[1, 6] = [0.2, 0, 0, 0, 0]
        learner.q[1, 7] = [0, 0, 0, 3.0, 0]
        rows, states, actions = np.array([0, 1, 1]), np.array([3, 4, 2]), np.array([1, 2, 0])
        learner.update_batch(rows, states, actions, np.array([1.0, 0.5, 0.25]), np.array([5, 6, 7]), np.array([1.0, 1.0, 0.0]))
        first = 1.0 if schedule == "visits" else 0.1  # the first visit's step
        assert learner.q[0, 3, 1] == pytest.approx(first * (1.0 + 0.9 * 1.0))
        assert learner.q[1, 4, 2] == pytest.approx(first * (0.5 + 0.9 * 0.2))
        assert learner.q[1, 2, 0] == pytest.approx(first * 0.25)  # terminated: no bootstrap from Q(s') = 3
        before = learner.q[0, 3, 1]
        learner.update_batch(rows[:1], states[:1], actions[:1], np.array([0.0]), np.array([5]), np.array([1.0]))
        second = 2**-0.7 if schedule == "visits" else 0.1
        assert learner.q[0, 3, 1] == pytest.approx(before + second * (0.9 - before))
        assert learner.counts[0, 3, 1] == 2 and learner.steps == 4


def test_a_chunk_is_learned_in_whole_vector_steps_as_one_call_learns_it(tmp_path):
    """23 arenas: pieces of 86 vector steps (1,978 agent-steps: whole steps, the most within 2,000, so the bar
    moves about every 2,000), the chunk's last step cut to the budget; the tables are one learn_vector call's."""
    spec = TrainSpec(env="warehouse", env_kwargs=TINY, algo="iql", seed=4, steps=2100, algo_config={"n_envs": 23, "alpha": 0.3})
    learner, bar = IQLLearner(spec, RunDir(tmp_path), None), Bar()
    learner.train_chunk(2102, Curve("warehouse"), bar)
    assert learner.agent_steps == 2102 and bar.updates == [1978, 124]
    venv = spec.vector_env_fn()(23)
    direct = IndependentQ.for_env(venv.envs[0], IQLConfig(n_envs=23, alpha=0.3), seed=4)
    direct.learn_vector(venv, 2102, seed=4)
    np.testing.assert_array_equal(learner.policy.q, direct.q)
    np.testing.assert_array_equal(learner.policy.counts, direct.counts)
    learner.close()


def test_an_env_without_a_vector_env_learns_its_training_env_in_pieces_into_tensorboard(tmp_path, without_vector_env, capsys):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    spec = TrainSpec(env=without_vector_env, env_kwargs=TWO, train_overrides={"shaping": 0.5}, algo="iql", seed=4, steps=2100,
                     algo_config={"alpha": 0.3})  # fmt: skip
    run = RunDir(tmp_path)
    threads = set(threading.enumerate())
    learner, bar = IQLLearner(spec, run, None), Bar()
    assert learner.venv is None
    curve = Curve(without_vector_env, writer=learner.writer)  # as marl train builds it
    learner.train_chunk(2100, curve, bar)
    learner.close()
    left = [t for t in set(threading.enumerate()) - threads if "tensorboard" in type(t).__module__]
    assert not left  # closed: its TensorBoard writer's thread is done
    assert learner.agent_steps == 2100 and bar.updates == [2000, 100]  # the bar (and a Ctrl-C) every 2,000 agent-steps
    assert capsys.readouterr().err == ""  # no bar of its own beside marl train's
    assert len(bar.postfixes) == len(curve.records) and bar.postfixes[-1] == (curve.postfix(),)
    # One call of learn on the spec's training env (its shaping included) learns the same tables and episodes.
    env = spec.env_fn(train=True)()
    direct = IndependentQ.for_env(env, IQLConfig(alpha=0.3), seed=4)
    records = direct.learn(env, 2100, seed=4, progress=False)
    np.testing.assert_array_equal(learner.policy.q, direct.q)
    assert [(r["agent_steps"], r["episode_return"]) for r in curve.records] == [(r["agent_steps"], r["episode_return"]) for r in records]
    assert len(records) == 2100 // (2 * 50)
    # The curve went to TensorBoard, every record at its agent-steps (written out by close).
    events = EventAccumulator(str(run.tensorboard / "iql"))
    events.Reload()
    scalars = [(e.step, e.value) for e in events.Scalars("episode/episode_return")]
    assert [s for s, _ in scalars] == [r["agent_steps"] for r in records]
    np.testing.assert_allclose([v for _, v in scalars], [r["episode_return"] for r in records], rtol=1e-6)


def test_learning_on_another_env_starts_an_episode_of_its_own():
    """No seed: the episode an earlier call left unfinished goes on only on that same env."""
    continuing = {"layout": "tiny", "n_robots": 2, "max_cycles": 12}
    env = warehouse_v0.parallel_env(**continuing)
    learner = IndependentQ.for_env(env, IQLConfig(), seed=1)
    first = learner.learn(env, 2 * 12, progress=False)  # a first call without a seed: an unseeded reset
    assert [r["episode_length"] for r in first] == [12]
    learner.learn(env, 2 * 7, progress=False)  # 7 steps into an episode
    other = warehouse_v0.parallel_env(**continuing)
    other.reset(seed=3)  # running an episode of its own
    records = learner.learn(other, 2 * 24, progress=False)
    assert [r["episode_length"] for r in records] == [12, 12] and other._step_count == 0
    venv = warehouse_v0.vector_env(num_envs=2, **continuing)
    learner = IndependentQ.for_env(venv.envs[0], IQLConfig(), seed=1)
    assert [r["episode_length"] for r in learner.learn_vector(venv, 4 * 12)] == [12, 12]
    learner.learn_vector(venv, 4 * 7)
    other = warehouse_v0.vector_env(num_envs=2, **continuing)
    other.reset(seed=3)
    other.step(np.zeros(other.num_envs, dtype=np.int64))  # one step into episodes of its own
    assert [r["episode_length"] for r in learner.learn_vector(other, 4 * 12)] == [12, 12]


def test_a_loaded_policy_is_the_saved_one(tmp_path):
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2, max_cycles=20)
    policy = IndependentQ.for_env(env, IQLConfig(exploration="ucb"), seed=7, occupancy_bits=True)
    policy.learn(env, 100, seed=0, progress=False)
    path = policy.save(tmp_path / "q.zip")
    with zipfile.ZipFile(path) as z:
        assert sorted(z.namelist()) == ["counts.npy", "meta.json", "q.npy"] and json.loads(z.read("meta.json"))["algo"] == "iql"
    again = IndependentQ.load(path)
    assert (again.agents, again.action_shape, again.config, again.seed, again.steps) == (policy.agents, policy.action_shape,
                                                                                       policy.config, 7, 100)  # fmt: skip
    assert again.encoder.to_dict() == policy.encoder.to_dict()
    np.testing.assert_array_equal(again.counts, policy.counts)
    assert IndependentQ.load(again.save(tmp_path / "again.zip")).seed == 7


@pytest.mark.parametrize("member", ["q.npy", "counts.npy"])
def test_a_file_whose_tables_have_another_shape_is_refused_naming_it(tmp_path, member):
    policy = IndependentQ.for_env(warehouse_v0.parallel_env(**TINY))
    path, damaged = policy.save(tmp_path / "q.zip"), tmp_path / "damaged.zip"
    buffer = io.BytesIO()
    np.save(buffer, np.zeros((1, 3, 5)))
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(damaged, "w") as dst:
        for name in src.namelist():
            dst.writestr(name, buffer.getvalue() if name == member else src.read(name))
    with pytest.raises(ValueError) as error:
        IndependentQ.load(damaged)
    assert str(error.value) == f"policy: {str(damaged)!r} holds tables of shape (1, 3, 5), expected {policy.q.shape}"


def test_a_file_that_is_no_zip_is_refused_naming_it(tmp_path):
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError) as error:
        IndependentQ.load(bad)
    assert str(error.value) == f"policy: {str(bad)!r} is not a readable IndependentQ file (BadZipFile: File is not a zip file)"


class UnservedEnv(WarehouseEnv):
    """The warehouse under a name no players serve (so no tabular encoder fits it)."""

    metadata = {**WarehouseEnv.metadata, "name": "unserved_v0"}


def test_mismatch_keeps_the_encoders_own_options_and_names_an_env_it_cannot_encode():
    policy = IndependentQ.for_env(warehouse_v0.parallel_env(layout="tiny", n_robots=2), occupancy_bits=True)
    assert policy.mismatch(warehouse_v0.parallel_env(layout="tiny", n_robots=2)) is None  # (its occupancy bits kept)
    assert policy.mismatch(UnservedEnv(layout="tiny", n_robots=2)) == (
        "env: no tabular state encoder for 'unserved_v0'; encoders exist for ['hide_and_seek', 'warehouse']")


def test_a_vector_step_of_over_1000_slots_is_a_piece_of_its_own(tmp_path):
    """126 arenas of 8 robots: 1,008 slots; 2,500 agent-steps are two whole steps and the last one cut to 484."""
    spec = TrainSpec(env="warehouse", env_kwargs={"layout": "tiny", "n_robots": 8, "max_cycles": 50}, algo="iql", seed=4,
                     steps=2500, algo_config={"n_envs": 126})  # fmt: skip
    learner, bar = IQLLearner(spec, RunDir(tmp_path), None), Bar()
    assert learner.venv.num_envs == 1008
    learner.train_chunk(2500, Curve("warehouse"), bar)
    assert learner.agent_steps == 2500 and bar.updates == [1008, 1008, 484]
    learner.close()
