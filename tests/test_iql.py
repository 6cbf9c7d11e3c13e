"""Independent Q-learners: convergence to the exact optimum on the teaching layout, what each
exploration strategy tries, persistence, and a resumed run seeding its own episodes."""

import numpy as np
import pytest

from envs import hide_and_seek_v0, warehouse_v0
from envs.warehouse.mdp import extract
from marl.mdp import evaluate_policy, value_iteration
from marl.runs import RunDir
from policies.iql import IndependentQ, IQLConfig, IQLLearner
from policies.training import Curve, TrainSpec
from policies.warehouse.encoder import WarehouseStateEncoder

GAMMA = 0.95


@pytest.fixture(scope="module")
def tiny_mdp():
    wmdp = extract(gamma=GAMMA, layout="tiny")
    return wmdp, value_iteration(wmdp.mdp, tol=1e-10).V


def exact_value_of_greedy(policy: IndependentQ, wmdp) -> np.ndarray:
    """The greedy policy's exact values on the extracted MDP (its states mapped to the encoder's)."""
    enc, greedy = policy.encoder, policy.greedy_actions()
    actions = []
    for s in range(wmdp.mdp.n_states):
        (row, col), loaded = wmdp.label(s)
        actions.append(greedy[(row * enc.width + col) * 2 + int(loaded)])
    return evaluate_policy(wmdp.mdp, np.array(actions))


@pytest.mark.parametrize("exploration", ["epsilon", "optimistic", "ucb"])
def test_greedy_policy_within_2_percent_of_the_optimum_on_tiny(exploration, tiny_mdp):
    wmdp, v_star = tiny_mdp
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1, max_cycles=200)
    config = IQLConfig(
        exploration=exploration, gamma=GAMMA, alpha=0.02, alpha_schedule="visits",
        epsilon_decay_steps=15_000, optimistic_value=2.0, ucb_c=0.3,
    )
    learner = IndependentQ.for_env(env, config, seed=0)
    untrained = exact_value_of_greedy(learner, wmdp)[wmdp.start_state]
    learner.learn(env, 30_000, seed=0, progress=False)
    start = wmdp.start_state
    value = exact_value_of_greedy(learner, wmdp)[start]
    assert untrained < 0.5 * v_star[start]  # the budget, not the initial table, does the work
    assert value >= v_star[start] - 0.02 * abs(v_star[start]), (value, v_star[start])


def test_exploration_strategies_differ_in_what_they_try():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1, max_cycles=50)
    counts = {}
    for exploration in ("epsilon", "optimistic", "ucb"):
        learner = IndependentQ.for_env(env, IQLConfig(exploration=exploration, epsilon_decay_steps=10**6), seed=0)
        learner.learn(env, 200, seed=0, progress=False)
        counts[exploration] = learner.counts[0]
    # UCB tries every action of a state once before repeating any.
    start = WarehouseStateEncoder.for_env(env).encode(env.reset(seed=0)[0]["robot_0"][None])[0]
    assert counts["ucb"][start].min() >= 1
    assert not np.array_equal(counts["epsilon"], counts["ucb"])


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


def test_occupancy_bits_see_a_neighbour():
    env = warehouse_v0.parallel_env(layout=["C...M"], n_robots=2)
    obs, _ = env.reset(seed=0, options={"start_cells": [(0, 1), (0, 2)]})
    enc = WarehouseStateEncoder.for_env(env, occupancy_bits=True)
    states = enc.encode(np.stack([obs["robot_0"], obs["robot_1"]]))
    assert states % 16 == pytest.approx([1, 4])  # robot_0 sees one east (bit 1), robot_1 one west (bit 4)
    assert [enc.cell_load(s) for s in states] == [((0, 1), False), ((0, 2), False)]


def test_save_load_round_trip_and_corrupt_file(tmp_path):
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1, max_cycles=50)
    learner = IndependentQ.for_env(env, IQLConfig(exploration="ucb"), seed=3)
    learner.learn(env, 500, seed=0, progress=False)
    path = learner.save(tmp_path / "q.zip")
    again = IndependentQ.load(path)
    assert np.array_equal(again.q, learner.q) and again.config == learner.config and again.steps == learner.steps
    obs, _ = env.reset(seed=1)
    assert again.act(obs) == learner.act(obs)
    # Resuming explores exactly as the original would have.
    assert again.act(obs, deterministic=False) == learner.act(obs, deterministic=False)
    (tmp_path / "bad.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable IndependentQ file"):
        IndependentQ.load(tmp_path / "bad.zip")
    with pytest.raises(ValueError, match="policy: no file at"):
        IndependentQ.load(tmp_path / "missing.zip")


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


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"exploration": "boltzmann"}, r"exploration: must be one of \['epsilon', 'optimistic', 'ucb'\]"),
        ({"alpha": 0.0}, r"alpha: must lie in"),
        ({"gamma": 1.5}, r"gamma: must lie in \[0, 1\]"),
        ({"alpha_schedule": "cosine"}, r"alpha_schedule: must be 'constant' or 'visits'"),
        ({"epsilon_decay_steps": 0}, r"epsilon_decay_steps: must be an integer >= 1"),
    ],
)
def test_bad_hyper_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        IQLConfig(**kwargs)


def test_iql_plays_hide_and_seek_with_multidiscrete_actions(tmp_path):
    from envs import hide_and_seek_v0

    env = hide_and_seek_v0.parallel_env(max_cycles=40)
    learner = IndependentQ.for_env(env, IQLConfig(epsilon_decay_steps=500), seed=0)
    assert learner.n_actions == 3 * 3 * 3 * 2 * 2
    records = learner.learn(env, 400, seed=0, progress=False)
    assert records and learner.counts.sum() == 400
    obs, _ = env.reset(seed=1)
    actions = learner.act(obs)
    assert all(env.action_space(a).contains(actions[a]) for a in actions)
    again = IndependentQ.load(learner.save(tmp_path / "hs.zip"))
    assert {a: v.tolist() for a, v in again.act(obs).items()} == {a: v.tolist() for a, v in actions.items()}
    # The coarse state tells the teams apart.
    states = learner.encoder.encode(np.stack([obs[a] for a in env.possible_agents]))
    teams = [a.startswith("hider") for a in env.possible_agents]
    assert len({s for s, t in zip(states, teams) if t} & {s for s, t in zip(states, teams) if not t}) == 0


def test_policy_file_with_damaged_metadata_gives_a_clear_error(tmp_path):
    import zipfile

    env = warehouse_v0.parallel_env(layout="tiny", n_robots=1, max_cycles=20)
    path = IndependentQ.for_env(env).save(tmp_path / "q.zip")
    damaged = tmp_path / "damaged.zip"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(damaged, "w") as dst:
        for name in src.namelist():
            dst.writestr(name, b'{"algo": "iql"}' if name == "meta.json" else src.read(name))
    with pytest.raises(ValueError, match="is not a readable IndependentQ file"):
        IndependentQ.load(damaged)


class _Recorded:
    """A real env (parallel or vector) whose ``step`` results are kept, every call forwarded."""

    def __init__(self, env):
        self._env, self.steps = env, []

    def step(self, actions):
        out = self._env.step(actions)
        self.steps.append(out)
        return out

    def __getattr__(self, name):
        return getattr(self._env, name)


class _Learner(IndependentQ):
    """IQL whose batches are kept as they go in (the real update still runs)."""

    def update_batch(self, rows, states, actions, rewards, next_states, alive):
        self.batches = getattr(self, "batches", []) + [(np.array(next_states), np.array(alive))]
        super().update_batch(rows, states, actions, rewards, next_states, alive)


BATCH_TASK = {"layout": "tiny", "n_robots": 2, "task": "batch", "n_parts": 1, "max_cycles": 12}


def test_iql_never_bootstraps_through_a_termination_and_learns_truncations_from_final_obs():
    """On the batch task (an episode terminates when the part is delivered, else is truncated at
    max_cycles), every terminated transition drops the bootstrap (alive 0) and every other keeps it;
    a truncated one lands on the episode's final observation (``final_obs``), not on the next
    episode's reset observation; the parallel path the same from its own step results."""
    venv = _Recorded(warehouse_v0.vector_env(num_envs=4, **BATCH_TASK))
    learner = _Learner.for_env(venv.envs[0], IQLConfig(epsilon_start=1.0, epsilon_end=1.0), seed=0)
    learner.learn_vector(venv, 8 * 300, seed=0)
    terminated = truncated = 0
    for (next_obs, _, terms, truncs, infos), (next_states, alive) in zip(venv.steps, learner.batches):
        np.testing.assert_array_equal(alive, 1.0 - terms)
        landing = next_obs.copy()
        if "_final_obs" in infos:
            landing[infos["_final_obs"]] = np.stack(infos["final_obs"][infos["_final_obs"]])
            cut = infos["_final_obs"] & truncs & ~terms
            truncated += int(np.count_nonzero(learner.encoder.encode(landing[cut]) != learner.encoder.encode(next_obs[cut])))
        np.testing.assert_array_equal(next_states, learner.encoder.encode(landing))
        terminated += int(terms.sum())
    assert terminated > 0 and truncated > 0  # both kinds happened, and truncations whose reset state differs

    env = _Recorded(warehouse_v0.parallel_env(**BATCH_TASK))
    learner = _Learner.for_env(env, IQLConfig(epsilon_start=1.0, epsilon_end=1.0), seed=0)
    learner.learn(env, 2 * 200, seed=0, progress=False)
    ends = set()
    for (next_obs, _, terms, truncs, _), (next_states, alive) in zip(env.steps, learner.batches):
        agents = list(next_obs)
        np.testing.assert_array_equal(alive, [1.0 - terms[a] for a in agents])
        np.testing.assert_array_equal(next_states, learner.encoder.encode(np.stack([next_obs[a] for a in agents])))
        ends |= {"terminated" for a in agents if terms[a]} | {"truncated" for a in agents if truncs[a]}
    assert ends == {"terminated", "truncated"}


@pytest.mark.parametrize("vector", [True, False], ids=["learn_vector", "learn"])
def test_training_in_chunks_equals_one_long_call(vector):
    """An episode left unfinished by one call goes on in the next (no reset, the same exploration
    stream): two chunks learn exactly what one call of their sum learns."""
    def trained(chunks):
        env = warehouse_v0.vector_env(num_envs=2, **BATCH_TASK) if vector else warehouse_v0.parallel_env(**BATCH_TASK)
        learner = IndependentQ.for_env(env.envs[0] if vector else env, IQLConfig(), seed=1)
        records = []
        for k, steps in enumerate(chunks):
            seed = 5 if k == 0 else None
            records += learner.learn_vector(env, steps, seed=seed) if vector else learner.learn(env, steps, seed=seed, progress=False)
        return learner, [(r["agent_steps"], r["episode_return"]) for r in records]

    whole, whole_records = trained([240])
    split, split_records = trained([4 * 7, 240 - 4 * 7])  # 7 steps in: mid-episode (12 steps a truncated episode)
    assert split.steps == whole.steps == 240
    np.testing.assert_array_equal(split.q, whole.q)
    assert split_records == whole_records and len(whole_records) >= 2


class _Postfix(_Bar):
    def __init__(self):
        self.updates, self.postfixes = [], []

    def update(self, n):
        self.updates.append(n)

    def set_postfix(self, *args, **kwargs):
        self.postfixes.append(args)


def test_the_iql_learner_trains_its_spec_on_the_vector_env_and_curves_every_episode(tmp_path):
    """IQLLearner (the CLI's learner): the spec's algo_config and seed, the batched vector env of
    ``n_envs`` arenas, one curve record per finished episode (its own return and deliveries), the
    bar moved by the agent-steps learned; the same spec trains the same tables."""
    from envs.vector import ArenaVectorEnv

    spec = TrainSpec(env="warehouse", env_kwargs={"layout": "tiny", "n_robots": 1, "max_cycles": 10}, algo="iql", seed=2,
                     steps=60, algo_config={"n_envs": 2, "alpha": 0.3})
    learners = []
    for k in range(2):
        learner = IQLLearner(spec, RunDir(tmp_path / str(k)), None)
        assert isinstance(learner.venv, ArenaVectorEnv) and learner.venv.num_arenas == 2 and learner.env is learner.venv.envs[0]
        assert learner.policy.config == IQLConfig(n_envs=2, alpha=0.3) and learner.policy.seed == 2
        curve, bar = Curve("warehouse"), _Postfix()
        learner.train_chunk(60, curve, bar)
        assert learner.agent_steps == 60 and sum(bar.updates) == 60
        assert [r["agent_steps"] for r in curve.records] == [20, 20, 40, 40, 60, 60]  # 2 arenas, 10-step episodes
        assert all(set(r) >= {"episode_return", "deliveries"} for r in curve.records)
        assert bar.postfixes and all(isinstance(args[0], dict) for args in bar.postfixes)
        learners.append((learner.policy.q.copy(), [r["episode_return"] for r in curve.records]))
        learner.close()
    np.testing.assert_array_equal(learners[0][0], learners[1][0])
    assert learners[0][1] == learners[1][1]


def test_mismatch_names_other_agents_and_another_layout():
    policy = IndependentQ.for_env(warehouse_v0.parallel_env(layout="tiny", n_robots=2))
    assert policy.mismatch(warehouse_v0.parallel_env(layout="tiny", n_robots=2)) is None
    assert policy.mismatch(warehouse_v0.parallel_env(layout="tiny", n_robots=3)) == (
        "the policy has 2 agents ['robot_0', 'robot_1'], the env 3 ['robot_0', 'robot_1', 'robot_2']")
    message = policy.mismatch(warehouse_v0.parallel_env(layout="garment", n_robots=2))
    assert message == "the policy's state encoder does not fit the env (it differs in ['height', 'width']: another layout or observation)"


def test_a_seed_restarts_the_episode_and_records_carry_the_episodes_own_figures():
    """A seed forces a fresh reset even mid-episode (both paths); each record is its episode's own:
    length, KPIs and the return summed over that episode's mean rewards only."""
    continuing = {"layout": "tiny", "n_robots": 2, "max_cycles": 12}  # every episode 12 steps
    env = _Recorded(warehouse_v0.parallel_env(**continuing))
    learner = IndependentQ.for_env(env, IQLConfig(), seed=1)
    learner.learn(env, 2 * 7, seed=5, progress=False)
    assert env._step_count == 7
    records = learner.learn(env, 2 * 30, seed=5, progress=False)
    steps = env.steps[7:]
    assert env._step_count == 30 - 24 and len(records) == 2  # restarted: episodes of 12 steps from the reset
    for k, record in enumerate(records):
        own = steps[12 * k : 12 * (k + 1)]
        assert record["episode_length"] == 12
        assert record["episode_return"] == pytest.approx(sum(np.mean(list(r.values())) for _, r, *_ in own), abs=1e-12)
        assert "deliveries" in record  # the env's KPIs
    venv = warehouse_v0.vector_env(num_envs=2, **continuing)
    learner = IndependentQ.for_env(venv.envs[0], IQLConfig(), seed=1)
    learner.learn_vector(venv, 4 * 7, seed=5)
    records = learner.learn_vector(venv, 4 * 12, seed=5)
    assert venv.envs[0]._step_count == 0 and len(records) == 2  # restarted, then exactly one episode per arena
    assert all(r["episode_length"] == 12 and "deliveries" in r for r in records)


def test_learn_vector_plays_multidiscrete_actions():
    venv = hide_and_seek_v0.vector_env(num_envs=2, max_cycles=6)
    learner = IndependentQ.for_env(venv.envs[0], IQLConfig(), seed=0)
    records = learner.learn_vector(venv, venv.num_envs * 6, seed=0)
    assert learner.steps == venv.num_envs * 6 and len(records) == 2
    assert learner.counts.sum() == venv.num_envs * 6 and learner.q.shape[2] == int(np.prod(venv.single_action_space.nvec))
