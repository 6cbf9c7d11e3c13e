"""Hide-and-seek's batch of K arenas (envs/hide_and_seek/arenas.py) when its arenas are not in step:
one arena restarted mid-episode plays its preparation while another plays its play phase, and each
plays as its own parallel env (rewards, observations, state, infos, the counters); the batch's
state rows, each arena's reset observation, and the edge cases of one arena (no preparation, no
room, an agent on the play area's edge, the vision range, a box at the edge of reach)."""

import math

import numpy as np
import pytest

from envs import hide_and_seek_v0, hide_and_seek_v1
from envs.hide_and_seek.arenas import HideAndSeekArenas

#: An agent of each team outside the play area (x < 0): the out-of-area penalty in every arena.
OUTSIDE = {"agent_positions": {"hider_0": (-0.6, 6.5), "seeker_1": (12.6, 3.5)}}


def _step_both(vec, singles, rng, returns):
    """One random step of the vector env and of each arena's own parallel env: they agree, and each
    arena's rewards are its phase's (play: +-1 by team and the out-of-area penalty; preparation: 0
    for the seekers) and its team returns the running sums of its teams' mean rewards."""
    agents = singles[0].possible_agents
    N, K = len(agents), len(singles)
    hiders = np.array([a.startswith("hider") for a in agents])
    penalty = singles[0].config.out_of_area_penalty
    actions = rng.integers(0, vec.single_action_space.nvec, (K * N, 5))
    actions[:, 3] = rng.random(K * N) < 0.7  # grab and hold on: boxes move
    obs, rewards, *_ = vec.step(actions)
    batch = vec._batch
    for k, env in enumerate(singles):
        rows = slice(k * N, (k + 1) * N)
        o, r, _, _, info = env.step({a: actions[k * N + i] for i, a in enumerate(agents)})
        assert rewards[rows].tolist() == [r[a] for a in agents]
        assert obs[rows, : vec.actor_size].tobytes() == np.stack([o[a] for a in agents]).tobytes()
        assert vec.envs[k]._infos() == info
        assert batch.states(k).tobytes() == env.state()[None].tobytes()
        assert obs[rows, vec.actor_size :].tobytes() == np.tile(env.state(), (N, 1)).tobytes()
        shared, got = info[agents[0]], rewards[rows]
        if shared["preparation"]:
            assert (got[~hiders] == 0.0).all()
        else:
            hider = -1.0 if shared["hider_seen"] else 1.0
            outside = np.array([info[a]["out_of_play_area"] for a in agents])
            assert got.tolist() == (np.where(hiders, hider, -hider) + penalty * outside).tolist()
        returns[k] += (got[hiders].mean(), got[~hiders].mean())
        assert [shared["team_return_hider"], shared["team_return_seeker"]] == pytest.approx(returns[k].tolist(), abs=1e-9)
        assert int(batch.step_count[k]) == env._step_count
        assert [int(batch.play_steps[k]), int(batch.hidden_steps[k])] == [
            shared["play_steps"], round(shared["hidden_fraction"] * shared["play_steps"])]
    return rewards.reshape(K, N)


@pytest.mark.parametrize("outside", [True, False], ids=["agents-outside", "all-inside"])
@pytest.mark.parametrize("module", [hide_and_seek_v1, hide_and_seek_v0])
def test_an_arena_restarted_mid_episode_prepares_while_the_others_play(module, outside):
    """Arena 0 restarts 3 steps into the episode: for some steps arena 1 plays (seekers free, +-1,
    the penalty, the counters; no preparation shaping, though planks move about) while arena 0
    prepares (seekers frozen, 0 reward, no counters)."""
    kwargs = {"max_cycles": 16, "prep_fraction": 0.5}
    if module is hide_and_seek_v1:  # hiders start beside the planks at the door, which the shaping pays for
        kwargs.update(door_shaping=1.5, box_at_door_probability=1.0, hider_room_probability=1.0, hider_behind_box_probability=1.0)
    options = OUTSIDE if outside else None
    K = 2
    vec = module.vector_env(num_envs=K, with_state=True, **kwargs)
    vec.set_options(options)
    singles = [module.parallel_env(**kwargs) for _ in range(K)]
    vec.reset(seed=21)
    for k, env in enumerate(singles):
        env.reset(seed=21 + k, options=options)
    rng, returns = np.random.default_rng(4), np.zeros((K, 2))
    for _ in range(3):
        _step_both(vec, singles, rng, returns)
    vec.envs[0].reset(seed=40, options=options)  # arena 0 alone starts again
    singles[0].reset(seed=40, options=options)
    returns[0] = 0.0
    prep = vec._batch.prep_steps
    mixed = 0
    for _ in range(12):
        before = vec._batch.step_count.copy()
        rewards = _step_both(vec, singles, rng, returns)
        if before[1] >= prep > before[0]:  # arena 1 plays, arena 0 prepares
            mixed += 1
            assert (rewards[0, 2:] == 0.0).all() and (rewards[1] != 0.0).all()
    assert mixed == 3
    assert (returns != 0.0).all()  # both arenas' teams had play steps


def test_the_preparation_flag_of_state_and_infos_ends_with_the_preparation_steps():
    env = hide_and_seek_v1.parallel_env(max_cycles=10, prep_fraction=0.3)
    env.reset(seed=0)
    prep = env._batch.prep_steps
    flags = [(bool(env.state()[0]), env._infos()["hider_0"]["preparation"])]
    for _ in range(5):
        env.step({a: np.array([1, 1, 1, 0, 0]) for a in env.agents})
        flags.append((bool(env.state()[0]), env._infos()["hider_0"]["preparation"]))
    # state(): the step about to be played is a preparation step; infos: the step just played was one
    assert [s for s, _ in flags] == [t < prep for t in range(6)]
    assert [i for _, i in flags] == [True] + [t <= prep for t in range(1, 6)]


def test_without_preparation_the_first_step_is_a_play_step():
    env = hide_and_seek_v1.parallel_env(max_cycles=6, prep_fraction=0.0)
    _, infos = env.reset(seed=1)
    assert not infos["hider_0"]["preparation"] and env.state()[0] == 0.0
    _, rewards, *_ = env.step({a: np.array([1, 1, 1, 0, 0]) for a in env.agents})
    assert all(abs(r) >= 1.0 for r in rewards.values())
    assert env._infos()["hider_0"]["play_steps"] == 1


@pytest.mark.parametrize("use_compiled", [True, False])
def test_each_arena_of_a_vector_env_resets_as_its_own_parallel_env(use_compiled):
    """Random box spawns: every arena's boxes, agents and headings are its seed's own."""
    kwargs = {"n_boxes": 3, "max_cycles": 8}
    vec = hide_and_seek_v1.vector_env(num_envs=3, **kwargs)
    vec.envs[0].use_compiled = use_compiled
    obs, _ = vec.reset(seed=7)
    N = vec.agents_per_arena
    for k in range(3):
        env = hide_and_seek_v1.parallel_env(**kwargs)
        env.use_compiled = use_compiled
        o, _ = env.reset(seed=7 + k)
        assert obs[k * N : (k + 1) * N].tobytes() == np.stack([o[a] for a in env.possible_agents]).tobytes()
        assert vec._batch.states(k).tobytes() == env.state()[None].tobytes()
    assert vec._batch.states().shape == (3, vec._batch.state_space.shape[0])


def test_an_arena_must_have_the_configs_boxes():
    env = hide_and_seek_v1.parallel_env(n_boxes=2)
    env.reset(seed=0)
    other = hide_and_seek_v1.parallel_env(n_boxes=3)
    other.reset(seed=0)
    batch = env._batch
    with pytest.raises(ValueError, match=r"^arena: must have 2 boxes, got 3$"):
        batch.start(0, other.arena, None, np.zeros(batch.n_agents), 0.0, 0.0)


def test_the_per_team_counters_in_infos_are_integers():
    env = hide_and_seek_v1.parallel_env(max_cycles=6)
    _, infos = env.reset(seed=0)
    for _ in range(3):
        _, _, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
    info = infos["hider_0"]
    for key in ("grabs", "locks", "unlocks", "locked_boxes"):
        for team in ("hider", "seeker"):
            assert type(info[f"{key}_{team}"]) is int, key
    assert type(info["play_steps"]) is int and type(info["holding"]) is int


OPEN_PLAN = ["H..B....", "........", "..S.....", ".B..S...", "H......."]  # no room, no door


def test_a_plan_without_a_room_is_never_a_fort():
    env = hide_and_seek_v1.parallel_env(layout=OPEN_PLAN, hider_spawn="plan", box_spawn="plan", max_cycles=6,
                                        prep_fraction=0.5)  # fmt: skip
    env.reset(seed=0)
    assert env.room is None and env.fort_now is False
    for _ in range(4):  # past the end of preparation, where the fort test runs
        _, _, _, _, infos = env.step({a: np.array([1, 1, 1, 0, 1]) for a in env.agents})
    assert env.fort_now is False and infos["hider_0"]["fort"] is False and infos["hider_0"]["fort_now"] is False


def test_an_agent_on_the_play_areas_edge_is_inside_it():
    env = hide_and_seek_v1.parallel_env()
    width, height = env._batch.scale_xy.tolist()
    edges = {"hider_0": (0.0, 6.5), "hider_1": (width, 6.5), "seeker_0": (6.5, 0.0), "seeker_1": (-1e-9, 6.5)}
    _, infos = env.reset(seed=0, options={"agent_positions": edges})
    assert [infos[a]["out_of_play_area"] for a in edges] == [False, False, False, True]
    edges = {"hider_0": (6.5, height), "seeker_1": (6.5, height + 1e-9)}
    _, infos = env.reset(seed=0, options={"agent_positions": edges})
    assert [infos[a]["out_of_play_area"] for a in edges] == [False, True]


@pytest.mark.parametrize("vision_range, seen", [(2.0, [True, False]), (math.inf, [True, True])])
def test_an_agent_sees_no_further_than_the_vision_range(vision_range, seen):
    """A seeker looking east along an open row at a hider 1.5 m and then 3 m away (the others far off)."""
    env = hide_and_seek_v1.parallel_env(vision_range=vision_range)
    got = []
    for distance in (1.5, 3.0):
        place = {"seeker_0": (7.5, 8.5), "hider_0": (7.5 + distance, 8.5), "hider_1": (1.5, 1.5), "seeker_1": (2.5, 11.5)}
        heads = {"seeker_0": 0.0, "seeker_1": 0.5 * math.pi, "hider_1": math.pi, "hider_0": 0.0}
        _, infos = env.reset(seed=0, options={"agent_positions": place, "agent_headings": heads})
        got.append(infos["hider_0"]["seen"])
        assert infos["hider_0"]["hider_seen"] == got[-1]
    assert got == seen


def test_a_box_seen_just_within_reach_of_its_corner_is_grabbed():
    """The reach pre-check is exact at a square box's corner, where the centres are farthest apart."""
    env = hide_and_seek_v0.parallel_env(n_boxes=2)
    cfg = env.config
    half = 0.5 * cfg.box_size
    corner = np.array([8.5 + half, 8.5 + half])
    for d, grabbed in ((cfg.agent_radius + cfg.grab_reach - 1e-9, 0), (cfg.agent_radius + cfg.grab_reach + 1e-6, -1)):
        hider = corner + d / math.sqrt(2.0)
        place = {"hider_0": tuple(hider), "hider_1": (1.5, 1.5), "seeker_0": (10.5, 1.5), "seeker_1": (2.5, 11.5)}
        heads = {"hider_0": 0.75 * math.pi}  # facing the box's centre
        env.reset(seed=0, options={"agent_positions": place, "agent_headings": heads, "box_positions": [(8.5, 8.5), (3.5, 3.5)],
                                   "box_angles": [0.0, 0.0]})  # fmt: skip
        actions = {a: np.array([1, 1, 1, int(a == "hider_0"), 0]) for a in env.agents}
        _, _, _, _, infos = env.step(actions)
        assert infos["hider_0"]["holding"] == grabbed
