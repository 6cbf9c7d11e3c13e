"""The batched vector envs: slots in SuperSuit's order, their action checks, hide-and-seek's batch rules
(grabs, locks, unlocks, the fort bonus, door shaping) to the bit, curriculum knobs per arena. That each
arena plays the parallel env's episodes to the bit is the env contract's (test_env_contract.py)."""

import numpy as np
import pytest

from envs import hide_and_seek_v0, hide_and_seek_v1, warehouse_v0


def test_slot_order_is_superSuits_and_the_spaces_are_the_envs():
    vec = warehouse_v0.vector_env(num_envs=2, layout="garment", n_robots=4)
    env = warehouse_v0.parallel_env(layout="garment", n_robots=4)
    assert vec.single_observation_space == env.observation_space("robot_0")
    assert vec.single_action_space == env.action_space("robot_0")
    assert vec.observation_space.shape == (8, env.obs_size)
    obs, _ = vec.reset(seed=0)
    first, _ = env.reset(seed=0)
    assert obs[1].tobytes() == first["robot_1"].tobytes()  # slot k*N + i = agent i of arena k


def test_bad_actions_and_arguments_get_clear_errors():
    vec = warehouse_v0.vector_env(num_envs=2, layout="tiny", n_robots=2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions: must be 4 integers"):
        vec.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError, match=r"actions: every action must lie in \[0, 4\]"):
        vec.step(np.array([0, 1, 5, 0]))
    with pytest.raises(ValueError, match="num_envs"):
        warehouse_v0.vector_env(num_envs=0)
    with pytest.raises(ValueError, match="seed: need one seed per arena"):
        vec.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="render_mode"):
        warehouse_v0.vector_env(num_envs=1, render_mode="rgb_array")
    hs = hide_and_seek_v0.vector_env(num_envs=1, max_cycles=5)
    hs.reset(seed=0)
    with pytest.raises(ValueError, match=r"MultiDiscrete\(\[3, 3, 3, 2, 2\]\)"):
        hs.step(np.array([[0, 0, 0, 0, 2]] * 4))
    cont = warehouse_v0.vector_env(num_envs=1, layout="tiny", n_robots=1, continuous=True)
    cont.reset(seed=0)
    with pytest.raises(ValueError, match="finite and lie in"):
        cont.step(np.array([[2.0, 0.0]]))


def test_accepted_actions_move_the_robots():
    vec = warehouse_v0.vector_env(num_envs=2, layout="tiny", n_robots=1, slip=0.0)
    obs, _ = vec.reset(seed=0)
    before = obs[:, 0:2].copy()
    obs, *_ = vec.step(np.array([4, 0]))  # arena 0 east, arena 1 stays
    assert obs[0, 0] > before[0, 0] and obs[1, 0] == pytest.approx(before[1, 0], abs=1e-3)


@pytest.mark.parametrize(
    "module, kwargs, acted, action_seed",
    [
        pytest.param(hide_and_seek_v1, {"max_cycles": 30, "box_at_door_probability": 1.0, "hider_room_probability": 1.0},
                     ("grabs", "locks", "unlocks"), 6, id="v1"),
        pytest.param(hide_and_seek_v1, {"max_cycles": 30, "box_at_door_probability": 1.0, "hider_room_probability": 1.0,
                                        "grab_joint": "pivot"}, ("grabs", "locks", "unlocks"), 5, id="v1-pivot-grab"),
        pytest.param(hide_and_seek_v0, {"max_cycles": 30, "prep_fraction": 0.2, "rigid_locks": False}, ("grabs", "locks"), 5,
                     id="v0-joint-locks"),
    ],
)  # fmt: skip
def test_hide_and_seek_batch_plays_grabs_locks_and_unlocks_to_the_bit(module, kwargs, acted, action_seed):
    """Actions that grab, lock and unlock most of the time (the batch's per-arena rules; v1's weld
    grab turns held planks with their holders), across an autoreset. ``action_seed``: one whose
    random actions do unlock a box in this short run."""
    K, seed = 4, 11
    vec = module.vector_env(num_envs=K, **kwargs)
    assert type(vec._batch).__name__ == "HideAndSeekArenas"
    singles = [module.parallel_env(**kwargs) for _ in range(K)]
    agents = singles[0].possible_agents
    N, nvec = len(agents), singles[0].action_space(agents[0]).nvec
    obs, _ = vec.reset(seed=seed)
    for k, env in enumerate(singles):
        env.reset(seed=seed + k)
    rng = np.random.default_rng(action_seed)
    used = {"grabs": 0, "locks": 0, "unlocks": 0}
    for _ in range(2 * kwargs["max_cycles"] + 2):
        actions = rng.integers(0, nvec, size=(K * N, 5))
        actions[:, 3] = rng.random(K * N) < 0.8  # hold on to boxes
        actions[:, 4] = np.where(rng.random(K * N) < 0.6, nvec[4] - 1, rng.integers(0, nvec[4], K * N))  # unlock (v1) / press (v0)
        obs, rewards, _, _, infos = vec.step(actions)
        for k, env in enumerate(singles):
            slots = slice(k * N, (k + 1) * N)
            o, r, _, _, inf = env.step({a: actions[k * N + i] for i, a in enumerate(agents)})
            assert rewards[slots].tolist() == [r[a] for a in agents]
            if not env.agents:
                assert [infos["final_info"][k * N + i]["team_return_hider"] for i in range(N)] == [inf[a]["team_return_hider"] for a in agents]
                for key in used:
                    used[key] += inf[agents[0]][f"{key}_hider"] + inf[agents[0]][f"{key}_seeker"]
                o, _ = env.reset()
            assert obs[slots].tobytes() == np.stack([o[a] for a in agents]).tobytes()
            assert env.box_locks == vec.envs[k].box_locks and env.holding == vec.envs[k].holding
    assert all(used[key] for key in acted), used  # the rules did act: boxes were grabbed, locked (and unlocked)


def test_hide_and_seek_batch_pays_the_fort_bonus_and_door_shaping_as_the_parallel_env_does():
    """Hiders pressing lock beside a plank across the door: some arenas end preparation as a fort;
    the planks move about, so the door shaping pays something in every preparation step."""
    K, seed, kwargs = 6, 3, {"max_cycles": 12, "prep_fraction": 0.5, "box_at_door_probability": 1.0,
                             "hider_room_probability": 1.0, "fort_bonus": 3.0}  # fmt: skip
    vec = hide_and_seek_v1.vector_env(num_envs=K, door_shaping=2.0, **kwargs)
    singles = [hide_and_seek_v1.parallel_env(door_shaping=2.0, **kwargs) for _ in range(K)]
    agents = singles[0].possible_agents
    N, nvec = len(agents), singles[0].action_space(agents[0]).nvec
    vec.reset(seed=seed)
    for k, env in enumerate(singles):
        env.reset(seed=seed + k)
    rng = np.random.default_rng(0)
    bonus_steps = 0
    for _ in range(kwargs["max_cycles"]):
        actions = rng.integers(0, nvec, size=(K * N, 5))
        actions[:, 4] = 1  # lock whatever is within reach
        _, rewards, *_ = vec.step(actions)
        bonus_steps += int(np.count_nonzero(rewards >= 2.5))  # the bonus, give or take a few cm of shaping
        for k, env in enumerate(singles):
            _, r, *_ = env.step({a: actions[k * N + i] for i, a in enumerate(agents)})
            assert rewards[k * N : (k + 1) * N].tolist() == [r[a] for a in agents]
    assert bonus_steps >= 2  # at least one arena's two hiders were paid


def test_knobs_are_set_per_arena_and_apply_from_the_next_episode():
    from envs.hide_and_seek import forts, layouts
    from envs.vector import ArenaVectorEnv

    vec = hide_and_seek_v1.vector_env(num_envs=3, max_cycles=4)
    assert vec.knob_values("box_at_door_probability") == [0.0, 0.0, 0.0]
    vec.reset(seed=0)
    vec.set_knobs({"box_at_door_probability": [1.0, 0.0]}, arenas=[0, 2])
    vec.set_knobs({"hider_room_probability": 1.0})
    assert vec.knob_values("box_at_door_probability") == [1.0, 0.0, 0.0]
    assert vec.knob_values("hider_room_probability") == [1.0, 1.0, 1.0]
    door = layouts.find_room(vec.envs[0].plan).doors[0]
    pose, _ = forts.covering_pose(door, vec.config.wall_thickness, vec.config.box_dimensions)
    assert not np.allclose(vec.envs[0].box_positions[0], pose)  # not before the next episode
    for _ in range(4):
        *_, infos = vec.step(np.zeros((12, 5), dtype=np.int64) + [1, 1, 1, 0, 0])
    # The episode that just ended was played with the knobs of its start; the next has the new ones.
    assert infos["final_info"][0]["knobs"] == {"box_at_door_probability": 0.0, "hider_room_probability": 0.0, "fort_bonus": 0.0, "box_door_distance": 0.0,
                                                "box_door_min_distance": 0.0, "door_shaping": 0.0, "hider_behind_box_probability": 0.0,
                                                "room_shaping": 0.0}
    assert np.allclose(vec.envs[0].box_positions[0], pose, atol=1e-6)  # arena 0's next episode: a plank across the door
    assert not np.allclose(vec.envs[1].box_positions[0], pose, atol=1e-6)
    room = layouts.find_room(vec.envs[1].plan)
    assert all(room.contains(env.agent_positions[:2]).all() for env in vec.envs)  # every arena's hiders in their room
    with pytest.raises(ValueError, match=r"knobs: 'gravity' is not a knob of this env; its knobs are \['box_at_door_probability', 'hider_room_probability', 'fort_bonus', 'box_door_distance', 'box_door_min_distance', 'door_shaping', 'hider_behind_box_probability', 'room_shaping'\]"):
        vec.set_knobs({"gravity": 1.0})
    with pytest.raises(ValueError, match=r"knobs\['box_at_door_probability'\]: need one value per arena chosen \(3\), got 2"):
        vec.set_knobs({"box_at_door_probability": [0.1, 0.2]})
    with pytest.raises(ValueError, match=r"arenas: every index must be an integer in \[0, 2\], got 3"):
        vec.set_knobs({"box_at_door_probability": 0.1}, arenas=[3])
    with pytest.raises(ValueError, match="box_at_door_probability: must"):
        vec.set_knobs({"box_at_door_probability": 1.5})
    with pytest.raises(ValueError, match="with_state: must be True or False"):
        hide_and_seek_v1.vector_env(num_envs=1, with_state="yes")
    with pytest.raises(ValueError, match="with_state: needs an env with Box observations and a Box state_space"):
        ArenaVectorEnv(lambda: warehouse_v0.parallel_env(layout="tiny", n_robots=1), 1, with_state=True)


def test_set_knobs_is_atomic_and_arenas_and_seeds_are_checked():
    """A refused ``set_knobs`` sets nothing (a bad value after a good one included); ``arenas``
    takes only integer indices in range; ``reset``'s ``seed`` is None, an int or one int per arena
    (a float or a str is no sequence of seeds), and a refused reset leaves every arena as it was."""
    vec = hide_and_seek_v1.vector_env(num_envs=2, max_cycles=4)
    first, _ = vec.reset(seed=0)
    with pytest.raises(ValueError) as error:
        vec.set_knobs({"fort_bonus": 0.3, "box_at_door_probability": 9})
    assert str(error.value) == "box_at_door_probability: must lie in [0.0, 1.0], got 9"
    assert vec.knob_values("fort_bonus") == [0.0, 0.0]
    for arenas, message in (([0.7], "arenas: every index must be an integer in [0, 1], got 0.7"),
                            (["a"], "arenas: every index must be an integer in [0, 1], got 'a'"),
                            ([True], "arenas: every index must be an integer in [0, 1], got True"),
                            ([-1], "arenas: every index must be an integer in [0, 1], got -1"),
                            (1, "arenas: must be None or a sequence of arena indices (integers in [0, 1]), got 1")):
        with pytest.raises(ValueError) as error:
            vec.set_knobs({"fort_bonus": 0.3}, arenas=arenas)
        assert str(error.value) == message
    assert vec.knob_values("fort_bonus") == [0.0, 0.0]
    vec.set_knobs({"fort_bonus": [0.2, 0.1]}, arenas=np.array([1, 0]))
    assert vec.knob_values("fort_bonus") == [0.1, 0.2]
    what = "None, an integer >= 0, or a sequence of 2 such seeds (one per arena)"
    for seed, message in ((1.5, f"seed: must be {what}, got float 1.5"), ("3", f"seed: must be {what}, got str '3'"),
                          (-1, f"seed: must be {what}, got -1"), ([0, "a"], "seed[1]: must be None or an integer >= 0, got 'a'"),
                          ([[0, 1]], f"seed: must be {what}, got list [[0, 1]]")):
        with pytest.raises(ValueError) as error:
            vec.reset(seed=seed)
        assert str(error.value) == message
    assert vec.reset(seed=[0, 1])[0].tobytes() == first.tobytes()


@pytest.mark.parametrize("module, kwargs", [(warehouse_v0, {"layout": "tiny", "n_robots": 2, "max_cycles": 7, "shaping": 0.05}),
                                            (hide_and_seek_v0, {"max_cycles": 5, "prep_fraction": 0.2, "n_hiders": 1, "n_seekers": 2})], ids=["batched", "per-arena"])
def test_each_episode_return_after_an_autoreset_is_that_episodes_own_sum(module, kwargs):
    """``final_info["episode_return"]`` (what the learning curves read) is the sum over the episode's
    steps of its arena's mean reward, and ``episode_length`` its steps: nothing of an episode leaks into
    the next after the autoreset (three episodes per arena, batched and per-arena stepping)."""
    vec = module.vector_env(num_envs=2, **kwargs)
    n = vec.agents_per_arena
    vec.reset(seed=3)
    rng = np.random.default_rng(0)
    running, finished = np.zeros(2), [[], []]
    for _ in range(3 * kwargs["max_cycles"]):
        _, rewards, _, _, infos = vec.step(_random_actions(vec, rng))
        running += rewards.reshape(2, n).mean(axis=1)
        for k in range(2):
            if infos.get("_final_info", np.zeros(vec.num_envs, bool))[k * n]:
                info = infos["final_info"][k * n]
                finished[k].append((info["episode_return"], info["episode_length"], running[k]))
                running[k] = 0.0
    for k in range(2):
        assert len(finished[k]) == 3
        for got, length, own in finished[k]:
            assert length == kwargs["max_cycles"]
            assert got == pytest.approx(own, abs=1e-12)
    assert all(r != 0.0 for k in range(2) for r, _, _ in finished[k])  # non-zero sums: a leak would show


def _random_actions(vec, rng):
    space = vec.single_action_space
    if hasattr(space, "nvec"):
        return rng.integers(0, space.nvec, size=(vec.num_envs, len(space.nvec)))
    return rng.integers(0, space.n, size=vec.num_envs)


def test_knob_and_option_errors_and_one_arena_options():
    """The rest of the vector env's knob API worded and checked: a non-dict ``knobs``, an unknown
    name for ``knob_values``, two knobs set in one call, ``arenas`` that is not a flat sequence;
    and ``set_options`` on a single arena (checked by the arena's own env)."""
    vec = hide_and_seek_v1.vector_env(num_envs=2, max_cycles=4)
    with pytest.raises(ValueError) as error:
        vec.set_knobs([("fort_bonus", 0.1)])
    assert str(error.value) == "knobs: must be a dict from knob name to value, got list"
    with pytest.raises(ValueError) as error:
        vec.knob_values("gravity")
    assert str(error.value) == ("name: 'gravity' is not a knob of this env; its knobs are ['box_at_door_probability', 'hider_room_probability', "
                                "'fort_bonus', 'box_door_distance', 'box_door_min_distance', 'door_shaping', 'hider_behind_box_probability', 'room_shaping']")
    vec.set_knobs({"fort_bonus": 0.25, "door_shaping": [0.5, 0.75]})
    assert vec.knob_values("fort_bonus") == [0.25, 0.25] and vec.knob_values("door_shaping") == [0.5, 0.75]
    with pytest.raises(ValueError) as error:
        vec.set_knobs({"fort_bonus": 0.3}, arenas=[[0, 1]])
    assert str(error.value) == "arenas: must be None or a sequence of arena indices (integers in [0, 1]), got [[0, 1]]"
    one = warehouse_v0.vector_env(num_envs=1, layout="tiny", n_robots=1)
    one.set_options({"start_cells": [(2, 0)]})
    obs, _ = one.reset(seed=0)
    assert one.envs[0].robot_cells == [(2, 0)]
    one.set_options(None)
    assert one._options is None
