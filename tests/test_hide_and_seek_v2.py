"""hide_and_seek_v2: v1's game with a preparation long enough for a fort (issue 30), registered,
and the claim behind it: the scripted fort builders finish the fort in time."""

from dataclasses import fields

import numpy as np

from envs import hide_and_seek_v1, hide_and_seek_v2, registry
from envs.hide_and_seek.config import HideAndSeekConfig, HideAndSeekV2Config
from marl.evaluate import TeamPolicy, run_episodes
from policies.hide_and_seek.scripted import FortBuildingHiders, RaidingSeekers


def test_v2_is_v1_with_48_steps_of_preparation_and_the_same_play():
    v1, v2 = HideAndSeekConfig(), HideAndSeekV2Config()
    differ = {f.name for f in fields(HideAndSeekConfig) if getattr(v1, f.name) != getattr(v2, f.name)}
    assert differ == {"max_cycles", "prep_fraction"}
    assert (v2.prep_steps, v2.max_cycles - v2.prep_steps) == (48, 48) and (v1.prep_steps, v1.max_cycles - v1.prep_steps) == (32, 48)
    env = hide_and_seek_v2.parallel_env()
    assert env.metadata["name"] == "hide_and_seek_v2" and env.config.VERSION == 2
    assert env.observation_space("hider_0") == hide_and_seek_v1.parallel_env().observation_space("hider_0")


def test_v2_is_registered_with_v1s_options():
    entry = registry.ENVS["hide_and_seek_v2"]
    assert entry.load() is hide_and_seek_v2
    assert [o.flag for o in entry.options] == [o.flag for o in registry.ENVS["hide_and_seek"].options]


def test_v1s_episode_with_v2s_lengths_is_v2s_episode():
    """v2 changes no rule: v1 given v2's two lengths plays v2's episode, observation for observation."""
    a, b = hide_and_seek_v2.parallel_env(), hide_and_seek_v1.parallel_env(max_cycles=96, prep_fraction=0.5)
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    rng = np.random.default_rng(0)
    while a.agents:
        actions = {agent: a.action_space(agent).sample() for agent in a.agents}
        for agent in actions:
            actions[agent] = rng.integers(0, a.action_space(agent).nvec)
        oa, ra, *_ = a.step(actions)
        ob, rb, *_ = b.step(actions)
        assert all(np.array_equal(oa[k], ob[k]) for k in oa) and ra == rb


def test_the_scripted_fort_builders_have_the_fort_standing_as_preparation_ends():
    """The learnability claim in miniature (docs: 0.945 over 200 held-out episodes; v1: 0.58): on 20
    seeded episodes of the default start the builders' fort stands at the end of preparation in at least 17."""

    def make(env):
        hiders, seekers = FortBuildingHiders(env), RaidingSeekers(env)
        return TeamPolicy({a: hiders if a.startswith("hider") else seekers for a in env.possible_agents})

    infos = [r["final_infos"]["hider_0"] for r in run_episodes(make, hide_and_seek_v2.parallel_env, 20, seed=3000)]
    assert sum(i["fort"] for i in infos) >= 17 and np.mean([i["hidden_fraction"] for i in infos]) >= 0.95
