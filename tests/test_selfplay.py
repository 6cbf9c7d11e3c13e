"""The self-play recipe: the critic reads state(), the actor does not; the schedules set the curriculum and record the emergence figures."""

import numpy as np
import pytest
import torch

from envs import hide_and_seek_v1
from envs.hide_and_seek import forts
from policies.ppo import SharedPPO
from policies.selfplay import SelfPlayConfig, StateObservations, base_envs, schedules, selfplay_model

CONFIG = SelfPlayConfig(n_envs=1, n_steps=40, batch_size=80, n_epochs=1, net_arch=(16,), door_probability=1.0, final_door_probability=0.0, curriculum_share=1.0)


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


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    model, vec = selfplay_model(env_fn, CONFIG, seed=0)
    records = []
    envs = base_envs(vec)
    model.learn(320, callback=schedules(CONFIG, 320, records, vec_envs=envs))
    return model, envs, records, tmp_path_factory.mktemp("selfplay")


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


def test_schedules_set_the_curriculum_and_record_emergence_figures(trained):
    model, envs, records, _ = trained
    assert len(envs) == 1 and records
    assert set(records[0]) >= {"hidden_fraction", "fort", "chase_share", "box_movement_prep", "locks_hider", "hider_return"}
    # The door probability fell from 1.0 as training went: the last rollout set it below the first,
    # on the env itself (a wrapper would keep a write to itself and the env would never see it).
    assert records[0]["box_at_door_probability"] == 1.0 and envs[0].box_at_door_probability < 1.0
    assert envs[0] is envs[0].unwrapped
    assert model.ent_coef < CONFIG.ent_coef


def test_the_schedule_reaches_the_episodes_the_learner_plays():
    config = SelfPlayConfig(n_envs=2, n_steps=20, batch_size=40, n_epochs=1, net_arch=(8,), curriculum_share=1.0)
    model, vec = selfplay_model(env_fn, config, seed=0)
    envs = base_envs(vec)
    model.learn(40, callback=schedules(config, 10**9, [], vec_envs=envs))  # the schedule stays at its start: both knobs 1
    for env in envs:
        assert env.box_at_door_probability == 1.0 and env.hider_room_probability == 1.0
        env.reset(seed=5)
        assert env.room.contains(env.agent_positions[:2]).all()  # the hiders start in their room
        assert bool(forts.covering_pose(env.room.doors[0], env.config.wall_thickness, env.config.box_dimensions)[0].tolist()
                    in [b.tolist() for b in env.box_positions])  # a plank starts across the door


def test_a_saved_model_acts_on_bare_observations(trained):
    model, _, _, folder = trained
    model.save(folder / "policy.zip")
    policy = SharedPPO.load(folder / "policy.zip")
    env = env_fn()
    obs, _ = env.reset(seed=1)
    actions = policy.act(obs, deterministic=True)
    assert all(env.action_space(a).contains(x) for a, x in actions.items())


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
