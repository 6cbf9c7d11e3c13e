"""The self-play recipe: the critic reads state(), the actor does not; the schedules set the curriculum
on every arena and record the emergence figures; the batched vector env gives SuperSuit's slots, so
policies saved by either path load and act the same."""

import json
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest
import torch

from envs import hide_and_seek_v1
from envs.hide_and_seek import forts
from policies.ppo import PPOConfig, SharedPPO
from policies.hide_and_seek.schedules import schedules
from policies.hide_and_seek.selfplay import SelfPlayConfig, StateObservations, base_envs, selfplay_model, standardise_groups, state_vector_env

CONFIG = SelfPlayConfig(n_envs=2, n_steps=40, batch_size=80, n_epochs=1, net_arch=(16,), curriculum_share=1.0, curriculum_gate=None,
                        curriculum=(("box_at_door_probability", 1.0, 0.0), ("hider_room_probability", 1.0, 0.0)))  # fmt: skip
#: The committed emergence run's policy: what users `marl eval`, so it must keep loading and acting as saved.
SAVED = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "emergence" / "policy.zip"


def env_fn():
    return hide_and_seek_v1.parallel_env(max_cycles=20)


def test_observations_end_with_the_state():
    env = StateObservations(env_fn())
    obs, _ = env.reset(seed=0)
    inner = env.env
    assert env.actor_size == inner.observation_space("hider_0").shape[0]
    for agent, vector in obs.items():
        assert vector[env.actor_size :].tolist() == inner.state().tolist()
        assert env.observation_space(agent).contains(vector)


def test_the_batched_slots_are_state_observations_to_the_bit():
    """Slot k*N+i of the batched env is StateObservations' vector of agent i in arena k, across an autoreset."""
    K = 2
    vec = state_vector_env(env_fn, K)
    singles = [StateObservations(env_fn()) for _ in range(K)]
    agents = singles[0].possible_agents
    N = len(agents)
    assert vec.single_observation_space == singles[0].observation_space(agents[0]) and vec.actor_size == singles[0].actor_size
    obs, _ = vec.reset(seed=3)
    expected = [e.reset(seed=3 + k)[0] for k, e in enumerate(singles)]
    space = singles[0].action_space(agents[0])
    space.seed(2)
    ended = 0
    for _ in range(25):
        for k, env in enumerate(singles):
            assert obs[k * N : (k + 1) * N].tobytes() == np.stack([expected[k][a] for a in agents]).tobytes()
        actions = np.stack([space.sample() for _ in range(K * N)])
        obs, _, _, truncations, infos = vec.step(actions)
        for k, env in enumerate(singles):
            expected[k], *_ = env.step({a: actions[k * N + i] for i, a in enumerate(agents)})
            if not env.agents:
                ended += 1
                final = np.stack(infos["final_obs"][k * N : (k + 1) * N])
                assert final.tobytes() == np.stack([expected[k][a] for a in agents]).tobytes()
                expected[k], _ = env.reset()
    assert ended == K


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    model, vec = selfplay_model(env_fn, CONFIG, seed=0)
    records = []
    envs = base_envs(vec)
    model.learn(640, callback=schedules(CONFIG, 640, records, vec_envs=envs))
    return model, vec, envs, records, tmp_path_factory.mktemp("selfplay")


def test_the_recipe_trains_on_the_batched_vector_env(trained):
    from envs.vector import ArenaVectorEnv

    model, vec, envs, *_ = trained
    arenas = vec.venv.venv
    assert isinstance(arenas, ArenaVectorEnv) and arenas.with_state and arenas.num_arenas == CONFIG.n_envs
    assert envs == arenas.envs  # the knobs are set on the arenas themselves
    assert model.n_steps == CONFIG.n_steps and model.batch_size == CONFIG.batch_size and model.gamma == CONFIG.gamma


def test_the_actor_ignores_the_state_and_the_critic_reads_it(trained):
    model, *_ = trained
    policy = model.policy
    obs = torch.as_tensor(np.random.default_rng(0).uniform(0, 1, (4, model.observation_space.shape[0])), dtype=torch.float32)
    other = obs.clone()
    other[:, policy.actor_input_size :] += 0.5  # a different state, the same observations
    with torch.no_grad():
        same = [d.probs for d in policy.get_distribution(obs).distribution]
        moved = [d.probs for d in policy.get_distribution(other).distribution]
        assert all(torch.equal(a, b) for a, b in zip(same, moved))
        assert not torch.equal(policy.predict_values(obs), policy.predict_values(other))


def test_schedules_set_the_curriculum_on_every_arena_and_record_emergence_figures(trained):
    model, vec, envs, records, _ = trained
    # Two rollouts of 320 agent-steps: the knob was set to 1.0 at the first, 0.5 at the second, in every arena.
    assert vec.venv.venv.knob_values("box_at_door_probability") == [0.5, 0.5]
    assert [env.box_at_door_probability for env in envs] == [0.5, 0.5]
    assert all(env is env.unwrapped for env in envs)  # on the envs themselves, not on a wrapper
    # 20-step episodes: two per arena per rollout, each read from its arena's final info.
    assert len(records) == 8
    assert set(records[0]) >= {"hidden_fraction", "fort", "chase_share", "box_movement_prep", "locks_hider", "grabs_seeker", "hider_return"}
    # Each record has the knob its episode was played with: the first episodes began at learn()'s reset, before the
    # schedule (the env's default, 0), the next after 1.0 was set, and the last after 0.5.
    assert [r["box_at_door_probability"] for r in records] == [0.0] * 2 + [1.0] * 4 + [0.5] * 2
    assert all(r["hider_room_probability"] == r["box_at_door_probability"] for r in records)
    assert all(0.0 <= r["hidden_fraction"] <= 1.0 and r["chase_share"] == pytest.approx(1.0 - r["hidden_fraction"]) for r in records)
    assert model.ent_coef < CONFIG.ent_coef


@pytest.mark.parametrize("threshold, expected", [(1.1, [1.0] * 4), (0.0, [1.0, 0.75, 0.5, 0.25])])
def test_the_gate_holds_the_curriculum_until_the_figure_is_reached(threshold, expected):
    """Four rollouts of 80 agent-steps (one 20-step episode per arena); the clock runs only while the
    gate is open: never (no hidden fraction reaches 1.1), or from the first two finished episodes on."""
    config = SelfPlayConfig(n_envs=1, n_steps=20, batch_size=80, n_epochs=1, net_arch=(8,), curriculum_share=1.0,
                            curriculum=(("box_at_door_probability", 1.0, 0.0),), curriculum_gate=("hidden_fraction", threshold, 1))  # fmt: skip
    model, vec = selfplay_model(env_fn, config, seed=0)
    envs, records, seen = base_envs(vec), [], []
    callback = schedules(config, 320, records, vec_envs=envs)

    class Watch(type(callback).__mro__[1]):  # BaseCallback: the knob each rollout starts with
        def _on_rollout_start(self):
            seen.append(envs[0].box_at_door_probability)

        def _on_step(self):
            return True

    from stable_baselines3.common.callbacks import CallbackList

    model.learn(320, callback=CallbackList([callback, Watch()]))
    assert seen == expected
    assert [r["curriculum_clock"] for r in records] == ([0] * 4 if threshold > 1 else [0, 80, 160, 240])
    with pytest.raises(ValueError, match=r"curriculum_gate: must be None or \(one of \['hidden_fraction'"):
        SelfPlayConfig(curriculum_gate=("wins", 0.5, 10))
    assert SelfPlayConfig.from_dict({"curriculum_gate": ["fort", 0.4, 400]}).curriculum_gate == ("fort", 0.4, 400)


def test_the_learning_rate_follows_the_budget_across_learn_calls():
    """Trained in three learn() calls of one rollout each (as the emergence benchmark trains in
    chunks), each update runs at the rate the budget's progress gives at its rollout's start, not at
    SB3's own progress, which restarts at every call (it would give the final rate every time)."""
    model, vec = selfplay_model(env_fn, CONFIG, seed=0)
    callback = schedules(CONFIG, 960, [], vec_envs=base_envs(vec))
    rates = []
    for _ in range(3):
        model.learn(320, callback=callback, reset_num_timesteps=False)
        rates.append(model.policy.optimizer.param_groups[0]["lr"])
    start, end = CONFIG.learning_rate, CONFIG.final_learning_rate
    assert rates == pytest.approx([start, start + (end - start) / 3, start + 2 * (end - start) / 3])


def test_the_default_game_arenas_join_once_the_clock_runs_and_play_the_curriculums_end():
    config = SelfPlayConfig(n_envs=4, n_steps=20, batch_size=80, n_epochs=1, net_arch=(8,), curriculum_share=1.0, default_game_share=0.5,
                            curriculum=(("box_at_door_probability", 1.0, 0.0), ("fort_bonus", 4.0, 2.0)), curriculum_gate=None,
                            default_game_clock=1)  # fmt: skip
    assert config.curriculum_arenas == 2
    model, vec = selfplay_model(env_fn, config, seed=0)
    envs, records = base_envs(vec), []
    model.learn(960, callback=schedules(config, 10**7, records, vec_envs=envs))  # three rollouts of one 20-step episode per arena
    knobs = [(env.box_at_door_probability, env.fort_bonus) for env in envs]
    assert knobs[:2] == [pytest.approx((1.0, 4.0), abs=1e-3)] * 2 and knobs[2:] == [(0.0, 2.0)] * 2
    # Episode batches: at the env's default knobs (before any schedule), then the curriculum's start in
    # every arena (the clock was 0 when they were set), then the split the running clock brought.
    assert [r["curriculum_arena"] for r in records] == [True] * 8 + [True, True, False, False]
    assert [r["fort_bonus"] for r in records] == pytest.approx([0.0] * 4 + [4.0] * 4 + [4.0, 4.0, 2.0, 2.0], abs=1e-3)
    with pytest.raises(ValueError, match=r"default_game_share: must lie in \[0.0, 1.0\]"):
        SelfPlayConfig(default_game_share=1.5)
    later = replace(config, default_game_clock=500)  # the clock runs 320 agent-steps a rollout: the arenas split at 640
    model, vec = selfplay_model(env_fn, later, seed=0)
    records = []
    model.learn(1280, callback=schedules(later, 10**7, records, vec_envs=base_envs(vec)))
    assert [r["curriculum_arena"] for r in records] == [True] * 12 + [True, True, False, False]


def test_advantage_groups_standardise_the_curriculum_and_the_default_game_apart():
    """After each rollout the buffer's advantages are standardised within each arena group (one
    20-step episode per rollout: rollout 1 all curriculum, rollouts 2-3 arenas 0-1 curriculum, 2-3 default)."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    def standardised(values) -> bool:
        return abs(values.mean()) < 1e-5 and abs(values.std() - 1.0) < 1e-5

    for on in (True, False):
        config = SelfPlayConfig(n_envs=4, n_steps=20, batch_size=80, n_epochs=1, net_arch=(8,), curriculum_share=1.0, default_game_share=0.5,
                                curriculum=(("box_at_door_probability", 1.0, 0.0),), curriculum_gate=None, default_game_clock=1,
                                advantage_groups=on)  # fmt: skip
        model, vec = selfplay_model(env_fn, config, seed=0)
        seen = []

        class Watch(BaseCallback):  # after the schedules: the advantages PPO trains on
            def _on_rollout_end(self):
                seen.append(self.model.rollout_buffer.advantages.copy())

            def _on_step(self):
                return True

        model.learn(960, callback=CallbackList([schedules(config, 10**7, [], vec_envs=base_envs(vec)), Watch()]))
        assert [a.shape for a in seen] == [(20, 16)] * 3  # 20 steps x 16 slots, 4 slots per arena
        groups = [seen[0], seen[-1][:, :8], seen[-1][:, 8:]]  # all curriculum; then arenas 0-1 and 2-3
        assert [standardised(g) for g in groups] == ([True] * 3 if on else [False] * 3)

    rows = np.concatenate([np.full((3, 4), 10.0), np.arange(12.0).reshape(3, 4)], axis=1)  # a constant group, a spread one
    standardise_groups(rows, np.array([[True, False]] * 3), 4)
    assert rows[:, :4].tolist() == [[0.0] * 4] * 3  # a group of one value is only centred
    assert rows[:, 4:].mean() == pytest.approx(0.0) and rows[:, 4:].std() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="advantage_groups: must be True or False, got 'yes'"):
        SelfPlayConfig(advantage_groups="yes")


def test_the_gate_reads_only_the_curriculum_arenas_episodes():
    config = SelfPlayConfig(n_envs=4, n_steps=20, batch_size=80, n_epochs=1, net_arch=(8,), curriculum_share=1.0, default_game_share=0.5,
                            curriculum=(("box_at_door_probability", 1.0, 0.0),), curriculum_gate=("fort", 1.0, 2),
                            default_game_clock=1)  # fmt: skip
    model, vec = selfplay_model(env_fn, config, seed=0)
    envs, records = base_envs(vec), []
    callback = schedules(config, 10**6, records, vec_envs=envs)
    model.learn(640, callback=callback)
    assert callback.clock == 0 and all(r["curriculum_arena"] for r in records)  # no default arenas before the gate opens
    for i, r in enumerate(records):  # forts only in (pretend) default-game episodes: the gate must stay shut
        r["curriculum_arena"], r["fort"] = i % 2 == 0, float(i % 2)
    model.learn(640, callback=callback, reset_num_timesteps=False)
    assert callback.clock == 0
    for r in records:
        r["fort"] = 1.0
    model.learn(640, callback=callback, reset_num_timesteps=False)
    assert callback.clock > 0


def test_the_schedule_reaches_the_episodes_the_learner_plays():
    config = SelfPlayConfig(n_envs=2, n_steps=20, batch_size=40, n_epochs=1, net_arch=(8,), curriculum_share=1.0)
    model, vec = selfplay_model(env_fn, config, seed=0)
    envs = base_envs(vec)
    model.learn(40, callback=schedules(config, 10**9, [], vec_envs=envs))  # the schedule stays at its start: both knobs 1
    for env in envs:
        assert env.box_at_door_probability == 1.0 and env.hider_room_probability == 1.0
        env.reset(seed=5)
        assert env.room.contains(env.agent_positions[:2]).all()  # the hiders start in their room
        pose, _ = forts.covering_pose(env.room.doors[0], env.config.wall_thickness, env.config.box_dimensions)
        offsets = [float(np.hypot(*(b - pose))) for b in env.box_positions]
        assert any(0.12 <= d <= 0.2 for d in offsets)  # a plank starts 12 to 20 cm in front of the door


def test_a_saved_model_acts_on_bare_observations(trained):
    model, _, _, _, folder = trained
    model.save(folder / "policy.zip")
    policy = SharedPPO.load(folder / "policy.zip")
    env = env_fn()
    obs, _ = env.reset(seed=1)
    actions = policy.act(obs, deterministic=True)
    assert all(env.action_space(a).contains(x) for a, x in actions.items())


def test_the_supersuit_path_trains_the_same_network():
    """One rollout and update on each path, same seed: the same samples, so the same weights."""
    config = SelfPlayConfig(n_envs=2, n_steps=30, batch_size=60, n_epochs=1, net_arch=(8,))
    models = []
    for batched in (True, False):
        model, vec = selfplay_model(env_fn, config, seed=4, batched=batched)
        model.learn(240, callback=schedules(config, 240, [], vec_envs=base_envs(vec)))
        models.append(model)
    a, b = models
    assert np.array_equal(a.rollout_buffer.observations, b.rollout_buffer.observations)
    assert np.array_equal(a.rollout_buffer.actions, b.rollout_buffer.actions)
    assert np.array_equal(a.rollout_buffer.rewards, b.rollout_buffer.rewards)
    for (name, x), (_, y) in zip(a.policy.state_dict().items(), b.policy.state_dict().items()):
        assert torch.equal(x, y), name


@pytest.mark.skipif(not SAVED.exists(), reason="the emergence run folder is not committed here")
def test_the_committed_policy_loads_and_acts_the_same_on_the_batched_env_and_on_bare_observations():
    from stable_baselines3 import PPO

    vec_model, vec = selfplay_model(hide_and_seek_v1.parallel_env, SelfPlayConfig(n_envs=2, batch_size=160), seed=0)
    model = PPO.load(SAVED, env=vec, device="cpu")  # SB3 checks the spaces: the same as when it was saved
    obs = vec.reset()
    single = StateObservations(hide_and_seek_v1.parallel_env())
    expected, _ = single.reset(seed=0)
    rows = np.stack([expected[a] for a in single.possible_agents])
    assert obs[:4].tobytes() == rows.tobytes()
    assert np.array_equal(model.predict(obs[:4], deterministic=True)[0], model.predict(rows, deterministic=True)[0])
    policy = SharedPPO.load(SAVED)  # and on bare observations, as marl eval plays it
    bare, _ = hide_and_seek_v1.parallel_env().reset(seed=0)
    assert all(np.array_equal(policy.act(bare)[a], model.predict(expected[a][None], deterministic=True)[0][0]) for a in bare)


def test_the_config_is_ppos_with_the_recipes_defaults_and_checks_its_own_fields():
    config = SelfPlayConfig()
    assert isinstance(config, PPOConfig) and config.n_envs == 16 and config.gamma == 0.98 and config.vf_coef == PPOConfig().vf_coef
    assert config.team_networks and config.pool_arenas == 2 and config.curriculum_arenas == 14  # the 2 default-game arenas are the pool's
    assert SelfPlayConfig.from_dict(asdict(config)) == config  # a run.json's "selfplay" reads back
    start = {"hider_room_probability": 1.0, "box_at_door_probability": 1.0, "box_door_distance": 0.2, "box_door_min_distance": 0.12,
             "hider_behind_box_probability": 1.0, "fort_bonus": 30.0}
    assert config.knobs_at(0.0) == start
    assert config.knobs_at(0.35) == pytest.approx({"hider_room_probability": 0.5, "box_at_door_probability": 0.5,
                                                   "box_door_distance": 0.2 + 3.8 * 0.7, "box_door_min_distance": 0.12,
                                                   "hider_behind_box_probability": 0.3, "fort_bonus": 30.0 * (1 - 0.35 / 0.8)})  # fmt: skip
    end = {"hider_room_probability": 0.0, "box_at_door_probability": 0.0, "box_door_distance": 4.0, "box_door_min_distance": 0.12,
           "hider_behind_box_probability": 0.0, "fort_bonus": 0.0}
    assert config.knobs_at(0.8) == config.knobs_at(1.0) == end  # the last 20%: the default game
    with pytest.raises(ValueError, match="curriculum: every entry must be"):
        SelfPlayConfig(curriculum=(("box_at_door_probability", 0.5),))
    own_share = SelfPlayConfig(curriculum=(("box_at_door_probability", 1.0, 0.0), ("fort_bonus", 10.0, 0.0, 0.8)), curriculum_share=0.4)
    assert own_share.knobs_at(0.2) == pytest.approx({"box_at_door_probability": 0.5, "fort_bonus": 7.5})
    assert own_share.knobs_at(0.8) == own_share.knobs_at(1.0) == {"box_at_door_probability": 0.0, "fort_bonus": 0.0}
    with pytest.raises(ValueError, match=r"curriculum\['fort_bonus'\] share: must lie in"):
        SelfPlayConfig(curriculum=(("fort_bonus", 10.0, 0.0, 1.5),))
    with pytest.raises(ValueError, match="n_steps"):
        SelfPlayConfig(n_steps=0)
    with pytest.raises(ValueError, match="final_learning_rate"):
        SelfPlayConfig(final_learning_rate=-1.0)


def test_team_networks_send_each_teams_gradient_to_its_own_layers_only(tmp_path):
    config = SelfPlayConfig(n_envs=1, n_steps=40, batch_size=80, n_epochs=1, net_arch=(16,), team_networks=True)
    model, vec = selfplay_model(env_fn, config, seed=0)
    model.learn(160)  # trains end to end
    policy = model.policy
    env = StateObservations(env_fn())
    obs, _ = env.reset(seed=2)
    hiders, seekers = (team.parameters() for team in policy.mlp_extractor.teams)
    hider_params, seeker_params = list(hiders), list(seekers)
    for agents, own, other in ((["hider_0", "hider_1"], hider_params, seeker_params), (["seeker_0", "seeker_1"], seeker_params, hider_params)):
        policy.zero_grad()
        batch = torch.as_tensor(np.stack([obs[a] for a in agents]))
        actions = torch.as_tensor(np.stack([env.action_space(a).sample() for a in agents]))
        values, log_prob, entropy = policy.evaluate_actions(batch, actions)
        (values.sum() + log_prob.sum() + entropy.sum()).backward()
        assert all(p.grad is None or not p.grad.any() for p in other), f"{agents[0]}'s samples reached the other team's layers"
        assert any(p.grad is not None and p.grad.any() for p in own)
    model.save(tmp_path / "policy.zip")
    loaded = SharedPPO.load(tmp_path / "policy.zip")
    bare = env_fn()
    observations, _ = bare.reset(seed=1)
    reloaded, original = loaded.act(observations), SharedPPO(model).act(observations)
    assert {a: x.tolist() for a, x in reloaded.items()} == {a: x.tolist() for a, x in original.items()}


@pytest.mark.parametrize("name", ["emergence", "emergence_resumed", "emergence_v2"])
def test_the_committed_emergence_runs_are_ones_marl_eval_reads(capsys, name):
    """Their policies' critics read state() as well: each fits the bare env (the actor's view) and
    marl eval plays every match-up with it; a run.json naming another env is refused."""
    from marl.app.cli import main
    from marl.app.training import load_run

    folder = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / name
    spec, policy = load_run(folder)
    assert policy.mismatch(hide_and_seek_v1.parallel_env()) is None
    assert "state" in policy.mismatch(hide_and_seek_v1.parallel_env(n_boxes=3))  # another state size
    assert main(["eval", str(folder), "--episodes", "1", "--json"]) == 0
    matchups = json.loads(capsys.readouterr().out)["matchups"]
    assert {m["hiders"] for m in matchups} >= {"trained", "random", "hiding", "fort-building"}


def _fort_if_locked_where_it_lies(env, seed: int) -> bool:
    """Whether the plank nearest the door's covering pose, locked by the hiders where it starts, makes a fort."""
    env.reset(seed=seed)
    pose, _ = forts.covering_pose(env.room.doors[0], env.config.wall_thickness, env.config.box_dimensions)
    locked = np.arange(len(env.box_positions)) == int(np.argmin(np.hypot(*(env.box_positions - pose).T)))
    return forts.is_fort(env.room, env.config.wall_thickness, env.box_positions, env.box_angles, env.arena.box_half_extents,
                         locked, env.arena.static_boxes)  # fmt: skip


def test_the_recipes_nearest_start_is_never_a_fort_when_locked_where_the_plank_lies():
    """The curriculum's first start must need a push: the fort test passes a plank up to 0.10 m off its
    covering pose, and a start inside that taught the fourth run to lock at once (docs/experiments/2026-12-emergence.md)."""
    env = hide_and_seek_v1.parallel_env(**{k: v for k, v in SelfPlayConfig().knobs_at(0.0).items() if k != "fort_bonus"})
    assert not any(_fort_if_locked_where_it_lies(env, seed) for seed in range(60))
    # ... while the fourth run's start (0.05-0.15 m) was one in about half the episodes.
    old = hide_and_seek_v1.parallel_env(hider_room_probability=1.0, box_at_door_probability=1.0, box_door_distance=0.15,
                                        box_door_min_distance=0.05)  # fmt: skip
    assert 15 <= sum(_fort_if_locked_where_it_lies(old, seed) for seed in range(60)) <= 45


def test_an_evaluation_rows_figures_do_not_hang_on_the_rows_before_it(monkeypatch):
    """Stochastic trained players and random ones draw from streams every row starts again: with a
    scripted opponent taken out of the registry, every other row plays the same episodes."""
    from marl.app.training import evaluate_run, load_run
    from policies.hide_and_seek.players import PLAYERS

    spec, policy = load_run(Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "emergence_resumed")
    every = evaluate_run(spec, policy, 2, progress=False)["rows"]
    monkeypatch.delitem(PLAYERS.opponents, "chasing")
    fewer = evaluate_run(spec, policy, 2, progress=False)["rows"]
    assert "trained vs chasing" in every and "trained vs chasing" not in fewer
    assert set(fewer) == set(every) - {"trained vs chasing"}
    assert all(fewer[name] == every[name] for name in fewer)


def test_team_networks_run_each_teams_layers_on_its_own_rows_with_the_masked_sums_numbers():
    """Routing rows to their team's layers gives the numbers of running both and masking (the
    module docstring's latent vector), and the same gradients up to summation order."""
    import torch

    from policies.hide_and_seek.team_networks import team_split_mlp_class

    torch.manual_seed(0)
    mlp = team_split_mlp_class()(12, [16, 16], torch.nn.Tanh, "cpu", 3)
    x = torch.randn(50, 12)
    x[:, 3] = (torch.rand(50) > 0.5).float()

    def masked(forward):
        flag = x[:, 3:4]
        return torch.cat([flag * forward(mlp.teams[0]), (1.0 - flag) * forward(mlp.teams[1])], dim=1)

    routed = (mlp.forward_actor(x), mlp.forward_critic(x))
    reference = (masked(lambda team: team.forward_actor(x)), masked(lambda team: team.forward_critic(x)))
    for got, expected in zip(routed, reference):
        assert torch.equal(got, expected)
    loss = lambda outputs: outputs[0].sum() + outputs[1].pow(2).sum()  # noqa: E731
    for got, expected in zip(torch.autograd.grad(loss(routed), list(mlp.parameters())),
                             torch.autograd.grad(loss(reference), list(mlp.parameters()))):  # fmt: skip
        torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-5)
    only_hiders = x.clone()
    only_hiders[:, 3] = 1.0  # a batch of one team: the other's layers see no row
    assert torch.equal(mlp.forward_actor(only_hiders)[:, 16:], torch.zeros(50, 16))
    only_seekers = x.clone()
    only_seekers[:, 3] = 0.0
    for batch in (only_hiders, only_seekers):  # one team's batch takes the path that gathers no rows
        flag = batch[:, 3:4]
        expected = torch.cat([flag * mlp.teams[0].forward_actor(batch), (1.0 - flag) * mlp.teams[1].forward_actor(batch)], dim=1)
        assert torch.equal(mlp.forward_actor(batch), expected)
    critic_inputs = x + 0.5 * torch.randn(50, 12)
    critic_inputs[:, 3] = x[:, 3]  # the critic's inputs carry the actor's team flags
    both = mlp.forward_both(x, critic_inputs)
    assert torch.equal(both[0], mlp.forward_actor(x)) and torch.equal(both[1], mlp.forward_critic(critic_inputs))
    assert all(torch.equal(a, b) for a, b in zip(mlp(x), routed))


def test_the_state_critic_reads_the_actors_and_the_critics_own_inputs_with_the_team_rows_read_once():
    """The policy's latents are the team networks' actor on the masked actor inputs and critic on
    the whole state, as two separate calls give them (actor and critic are the same width, so a
    swap would not show in the shapes)."""
    model, vec = selfplay_model(env_fn, replace(CONFIG, net_arch=(16, 16)), seed=0)
    policy = model.policy
    obs = torch.as_tensor(vec.reset())
    with torch.no_grad():
        pi_features, vf_features = policy.extract_features(obs)
        assert not torch.equal(pi_features, vf_features)  # the actor's inputs are masked
        latent_pi, latent_vf = policy._latents(obs)
        assert torch.equal(latent_pi, policy.mlp_extractor.forward_actor(pi_features))
        assert torch.equal(latent_vf, policy.mlp_extractor.forward_critic(vf_features))
        assert not torch.equal(latent_pi, latent_vf)


def test_a_team_feature_outside_the_actors_inputs_is_refused_by_name():
    from policies.hide_and_seek.selfplay import StateCriticPolicy

    model, _ = selfplay_model(env_fn, CONFIG, seed=0)
    kwargs = {**model.policy_kwargs, "team_feature": model.policy_kwargs["actor_size"]}
    with pytest.raises(ValueError, match="team_feature"):
        StateCriticPolicy(model.observation_space, model.action_space, lambda _: 0.0, **kwargs)
