"""The contract every registered env keeps, in every version: one test, parametrised over the registry.

The versions are the modules the registry's entries load (``envs.registry.ENVS``; an env's older
versions are entries of their own), so a new env or version is covered by registering it. Each
version runs with a short episode (``SHORT``); ``CASES`` adds kwargs per version (layouts, fleet
sizes, action kinds) where a check needs more than the defaults. The checks:

- PettingZoo's own ``parallel_api_test``, AEC ``api_test`` and (one step) ``parallel_seed_test``;
- metadata (``name`` is the version's module name), spaces cached and shared by every agent, a time
  limit that is a truncation, never a termination;
- same seed and same actions give bit-identical trajectories over whole episodes (PettingZoo 1.27's
  ``parallel_seed_test`` compares one step only), also after other episodes; other seeds differ;
- where the version has a ``vector_env``: arena k plays ``parallel_env`` reset with seed ``s + k``
  to the bit, slot by slot, across an autoreset (:mod:`envs.vector`);
- the guards, worded the same for every env: ``step()`` / ``render()`` / ``state()`` before
  ``reset()`` or after ``close()``, a step on a finished episode, actions that are not a dict, a
  live agent without an action, an unknown agent.

The last tests plant violations (an env whose reset ignores its seed, one that words a guard its
own way) and check that the contract's checks catch them.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from pettingzoo import ParallelEnv
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from envs import registry
from envs.warehouse import layouts as warehouse_layouts

#: Every version the registry offers (module names), each once.
VERSIONS = sorted({entry.module for entry in registry.ENVS.values()})

#: The keywords every version runs every check with: a short episode.
SHORT = {"max_cycles": 20}

API, SEED, VECTOR = "api", "seed", "vector"

OPEN_PLAN = """
    H.......S
    ..#...#..
    ..B...B..
    H.......S
"""

GARMENT_FLOOR = [row.replace("C", ".").replace("M", ".").replace("R", ".") for row in warehouse_layouts.LAYOUTS["garment"].split()]

#: More cases per version: ``(id, kwargs, checks)``; ``checks`` names the checks that run them.
CASES = {
    "envs.warehouse_v0": [
        ("tiny-1", {"layout": "tiny", "n_robots": 1}, {API}),
        ("garment-4", {"layout": "garment"}, {API}),
        ("large-32", {"layout": "large", "n_robots": 32, "max_cycles": 60}, {API}),
        ("garment-continuous", {"layout": "garment", "n_robots": 3, "continuous": True}, {API}),
        ("garment-agent-id", {"layout": "garment", "n_robots": 3, "agent_id": True}, {API}),
        ("garment-6", {"layout": "garment", "n_robots": 6, "max_cycles": 300}, {SEED}),
        ("garment-6-continuous", {"layout": "garment", "n_robots": 6, "max_cycles": 300, "continuous": True}, {SEED}),
        ("garment-8", {"layout": "garment", "n_robots": 8, "max_cycles": 300}, {SEED}),
        ("garment-4", {"layout": "garment", "n_robots": 4, "max_cycles": 25}, {VECTOR}),
        ("tiny-2", {"layout": "tiny", "n_robots": 2, "max_cycles": 10}, {VECTOR}),
        ("tiny-continuous", {"layout": "tiny", "n_robots": 2, "max_cycles": 15, "continuous": True}, {VECTOR}),
        ("garment-shaped-agent-id", {"layout": "garment", "n_robots": 3, "max_cycles": 20, "shaping": 0.02, "agent_id": True}, {VECTOR}),
    ],
    "envs.hide_and_seek_v0": [
        ("quadrant-2v2", {"layout": "quadrant"}, {API}),
        ("rooms-2v2", {"layout": "rooms", "max_cycles": 60}, {API}),
        ("text-plan-1v2", {"layout": OPEN_PLAN, "n_hiders": 1, "n_seekers": 2, "n_boxes": 1, "max_cycles": 40}, {API}),
        # The warehouse's garment floor (its racks as walls) drawn as a hide-and-seek plan: each env names only its own layouts.
        ("garment-3v2-no-boxes", {"layout": GARMENT_FLOOR, "n_hiders": 3, "n_seekers": 2, "n_boxes": 0, "n_rays": 8, "max_cycles": 40}, {API}),
        ("1v1-no-rays-short-sight", {"n_hiders": 1, "n_seekers": 1, "n_rays": 0, "vision_range": 3.0, "max_cycles": 30}, {API}),
        ("quadrant", {"layout": "quadrant", "max_cycles": 120, "prep_fraction": 0.25}, {SEED}),
        ("rooms", {"layout": "rooms", "max_cycles": 120, "prep_fraction": 0.25}, {SEED}),
        ("quadrant", {"layout": "quadrant", "max_cycles": 20, "prep_fraction": 0.3}, {VECTOR}),
        ("rooms-1v2-3-boxes", {"layout": "rooms", "n_hiders": 1, "n_seekers": 2, "n_boxes": 3, "max_cycles": 12}, {VECTOR}),
    ],
    "envs.hide_and_seek_v1": [
        ("30-steps", {"max_cycles": 30}, {API}),
        ("random-doors", {"max_cycles": 20, "random_doors": True}, {VECTOR}),
        ("1v1-1-box", {"n_hiders": 1, "n_seekers": 1, "n_boxes": 1, "max_cycles": 20}, {VECTOR}),
    ],
}


def load(version: str):
    return next(entry for entry in registry.ENVS.values() if entry.module == version).load()


def has_vector_env(version: str) -> bool:
    return callable(getattr(load(version), "vector_env", None))


def cases(check: str, versions=VERSIONS):
    """``(version, kwargs)`` params: every version with ``SHORT``, then its ``CASES`` for ``check``."""
    out = []
    for version in versions:
        name = version.rpartition(".")[2]
        out.append(pytest.param(version, dict(SHORT), id=f"{name}-short"))
        out += [pytest.param(version, kwargs, id=f"{name}-{case}") for case, kwargs, checks in CASES.get(version, []) if check in checks]
    return out


def each_version():
    return [pytest.param(version, id=version.rpartition(".")[2]) for version in VERSIONS]


def test_the_registry_offers_every_version_and_the_cases_name_only_registered_ones():
    assert {"envs.warehouse_v0", "envs.hide_and_seek_v0", "envs.hide_and_seek_v1", "envs.hide_and_seek_v2"} <= set(VERSIONS)
    assert set(CASES) <= set(VERSIONS)


# --- PettingZoo's API tests ------------------------------------------------------------------------


@pytest.mark.parametrize("version, kwargs", cases(API))
def test_parallel_api(version, kwargs):
    parallel_api_test(load(version).parallel_env(**kwargs), num_cycles=200)


@pytest.mark.parametrize("version, kwargs", cases(API))
# Hide-and-seek acts with MultiDiscrete actions; PettingZoo's test only suggests Box or Discrete.
@pytest.mark.filterwarnings("ignore:Action space for each agent probably:UserWarning")
def test_aec_api(version, kwargs):
    api_test(load(version).env(**kwargs), num_cycles=50)


@pytest.mark.parametrize("version, kwargs", cases(SEED))
def test_pettingzoo_seed_test(version, kwargs):
    parallel_seed_test(lambda: load(version).parallel_env(**kwargs), num_cycles=50)


# --- metadata, spaces, the time limit ---------------------------------------------------------------


@pytest.mark.parametrize("version", each_version())
def test_metadata_names_the_version_and_spaces_are_cached_and_shared(version):
    module = load(version)
    env = module.parallel_env(**SHORT)
    name = version.rpartition(".")[2]
    assert env.metadata["name"] == name and module.env(**SHORT).metadata["name"] == name
    assert env.metadata["is_parallelizable"] is True
    assert env.metadata["render_modes"] == ["rgb_array", "human"] and env.metadata["render_fps"] > 0
    first = env.possible_agents[0]
    for agent in env.possible_agents:
        assert env.observation_space(agent) is env.observation_space(first)
        assert env.action_space(agent) is env.action_space(first)


@pytest.mark.parametrize("version", each_version())
def test_the_time_limit_is_a_truncation_never_a_termination(version):
    env = load(version).parallel_env(max_cycles=5)
    env.reset(seed=0)
    space = env.action_space(env.possible_agents[0])
    space.seed(0)
    for t in range(5):
        _, _, terms, truncs, _ = env.step({a: space.sample() for a in env.agents})
        assert terms == dict.fromkeys(env.possible_agents, False)
        assert truncs == dict.fromkeys(env.possible_agents, t == 4)
    assert env.agents == []


# --- same seed, same actions: the same trajectory -----------------------------------------------------


def play(env, seed, action_seed: int = 1234):
    """One whole episode from ``reset(seed=seed)`` with actions drawn from the action space seeded
    ``action_seed`` (the same actions whatever the env's seed): ``[(obs, infos), step tuples...]``.
    Every observation must lie in the observation space."""
    obs, infos = env.reset(seed=seed)
    space = env.action_space(env.possible_agents[0])
    space.seed(action_seed)
    observations = env.observation_space(env.possible_agents[0])
    trace = [(obs, infos)]
    while env.agents:
        trace.append(env.step({a: space.sample() for a in env.agents}))
        assert all(observations.contains(o) for o in trace[-1][0].values()), f"an observation outside the space at step {len(trace) - 1}"
    return trace


def assert_identical(a, b):
    """Two traces of :func:`play` equal to the bit: arrays by dtype and bytes, the rest by ``==``."""
    assert len(a) == len(b)
    for t, (step_a, step_b) in enumerate(zip(a, b)):
        assert len(step_a) == len(step_b)
        for part_a, part_b in zip(step_a, step_b):
            assert part_a.keys() == part_b.keys()
            for agent in part_a:
                va, vb = part_a[agent], part_b[agent]
                if isinstance(va, np.ndarray):
                    assert va.dtype == vb.dtype and va.tobytes() == vb.tobytes(), (t, agent)
                else:
                    assert va == vb, (t, agent)


def check_same_seed_same_trajectory(make, seed: int = 11):
    """Two envs from ``make()``, the same seed and actions: bit-identical episodes (and plans)."""
    env_a, env_b = make(), make()
    a, b = play(env_a, seed), play(env_b, seed)
    assert_identical(a, b)
    if hasattr(env_a, "plan"):
        assert env_a.plan.rows == env_b.plan.rows
    start, end = a[0][0], a[-1][0]
    assert all(not np.array_equal(start[agent], end[agent]) for agent in start)  # the episode did something


@pytest.mark.parametrize("version, kwargs", cases(SEED))
def test_same_seed_and_actions_give_the_same_trajectory_over_whole_episodes(version, kwargs):
    check_same_seed_same_trajectory(lambda: load(version).parallel_env(**kwargs))


@pytest.mark.parametrize("version, kwargs", cases(SEED))
def test_different_seeds_differ(version, kwargs):
    make = load(version).parallel_env
    a, b = play(make(**kwargs), 11), play(make(**kwargs), 12)
    agent = next(iter(a[0][0]))
    first = slice(0, 31)  # within the reset and the first 30 steps
    assert not np.array_equal(np.stack([step[0][agent] for step in a[first]]), np.stack([step[0][agent] for step in b[first]]))


@pytest.mark.parametrize("version", each_version())
def test_a_reset_with_the_same_seed_replays_the_episode_after_other_episodes(version):
    env = load(version).parallel_env(max_cycles=30)
    first = play(env, 5)
    play(env, 99, action_seed=7)
    env.reset()
    assert_identical(first, play(env, 5))


# --- the vector env: the parallel env slot by slot ---------------------------------------------------


@pytest.mark.parametrize("version, kwargs", cases(VECTOR, [v for v in VERSIONS if has_vector_env(v)]))
def test_each_arena_of_the_vector_env_plays_the_parallel_envs_episodes_to_the_bit(version, kwargs):
    module = load(version)
    K, seed = 3, 40
    vec = module.vector_env(num_envs=K, **kwargs)
    singles = [module.parallel_env(**kwargs) for _ in range(K)]
    N = len(singles[0].possible_agents)
    assert vec.num_envs == K * N and vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    obs, _ = vec.reset(seed=seed)
    single_obs = [env.reset(seed=seed + k)[0] for k, env in enumerate(singles)]  # arena k: seed + k
    for k, env in enumerate(singles):
        expected = np.stack([single_obs[k][a] for a in env.possible_agents])
        assert obs[k * N : (k + 1) * N].tobytes() == expected.tobytes()
    space = singles[0].action_space(singles[0].possible_agents[0])
    space.seed(7)
    episode_ends = 0
    for t in range(2 * kwargs["max_cycles"] + 3):  # across an autoreset into a second episode
        actions = np.stack([space.sample() for _ in range(K * N)])
        obs, rewards, terms, truncs, infos = vec.step(actions)
        for k, env in enumerate(singles):
            slots = slice(k * N, (k + 1) * N)
            o, r, te, tr, inf = env.step({a: actions[k * N + i] for i, a in enumerate(env.possible_agents)})
            assert rewards[slots].tolist() == [r[a] for a in env.possible_agents]
            assert terms[slots].tolist() == [te[a] for a in env.possible_agents]
            assert truncs[slots].tolist() == [tr[a] for a in env.possible_agents]
            final = np.stack([o[a] for a in env.possible_agents])
            if not env.agents:  # the vector env has auto-reset this arena: final obs and infos in infos
                episode_ends += 1
                assert infos["_final_obs"][slots].all()
                assert np.stack(infos["final_obs"][slots]).tobytes() == final.tobytes()
                for i, agent in enumerate(env.possible_agents):
                    info = infos["final_info"][k * N + i]
                    assert {key: info[key] for key in inf[agent]} == inf[agent]
                    assert info["episode_length"] == kwargs["max_cycles"]
                    if hasattr(env, "kpis"):
                        assert info["kpis"] == env.kpis()
                reset_obs, _ = env.reset()  # the next episode continues the arena's own stream
                final = np.stack([reset_obs[a] for a in env.possible_agents])
            assert obs[slots].tobytes() == final.tobytes()
    assert episode_ends == 2 * K


# --- the guards, in one wording for every env ----------------------------------------------------------

BEFORE_RESET = "{what} called before reset() (or after close()); call reset() first"


def has_state(env) -> bool:
    return type(env).state is not ParallelEnv.state


def actions_for(env, agents):
    space = env.action_space(env.possible_agents[0])
    space.seed(0)
    return {a: space.sample() for a in agents}


def check_guards_before_reset(env):
    """``step()``, ``render()`` and (where the env has one) ``state()`` refuse to run without an episode."""
    calls = {"step()": lambda: env.step(actions_for(env, env.possible_agents)), "render()": env.render}
    if has_state(env):
        calls["state()"] = env.state
    for what, call in calls.items():
        with pytest.raises(RuntimeError) as error:
            call()
        assert str(error.value) == BEFORE_RESET.format(what=what)


@pytest.mark.parametrize("version", each_version())
def test_step_render_and_state_before_reset_or_after_close_say_call_reset_first(version):
    env = load(version).parallel_env(render_mode="rgb_array", **SHORT)
    check_guards_before_reset(env)
    env.reset(seed=0)
    env.step(actions_for(env, env.agents))
    env.close()
    check_guards_before_reset(env)
    env.reset(seed=0)  # and a reset brings it back
    assert env.render().ndim == 3


@pytest.mark.parametrize("version", each_version())
def test_a_step_on_a_finished_episode_says_call_reset_first(version):
    env = load(version).parallel_env(max_cycles=2)
    env.reset(seed=0)
    for _ in range(2):
        env.step(actions_for(env, env.agents))
    assert env.agents == []
    with pytest.raises(RuntimeError) as error:
        env.step(actions_for(env, env.possible_agents))
    assert str(error.value) == "step() called on a finished episode; call reset() first"


@pytest.mark.parametrize("version", each_version())
def test_bad_action_dicts_are_refused_in_one_wording(version):
    env = load(version).parallel_env(**SHORT)
    env.reset(seed=0)
    agents = env.possible_agents
    good = actions_for(env, agents)
    with pytest.raises(ValueError) as error:
        env.step(list(good.values()))
    assert str(error.value) == "actions: must be a dict from agent name to action, got list"
    with pytest.raises(ValueError) as error:
        env.step({a: good[a] for a in agents[:-1]})
    assert str(error.value) == f"actions: missing an action for [{agents[-1]!r}]; every live agent must act"
    for name in ("nobody", f"{agents[-1]}0"):  # a stranger, and a name like the agents' beyond the last
        unknown = f"agent: unknown agent {name!r}; agents are {agents}"
        with pytest.raises(ValueError) as error:
            env.step({**good, name: good[agents[0]]})
        assert str(error.value) == unknown
        for query in (env.observation_space, env.action_space):
            with pytest.raises(ValueError) as error:
                query(name)
            assert str(error.value) == unknown
    env.step(good)  # the refusals changed nothing: the episode goes on


@pytest.mark.parametrize("version", each_version())
def test_reset_options_that_are_not_a_dict_are_refused_in_one_wording(version):
    env = load(version).parallel_env(**SHORT)
    with pytest.raises(ValueError) as error:
        env.reset(seed=0, options="x")
    assert str(error.value) == "options: must be a dict (or None), got str 'x'"


@pytest.mark.parametrize("version", each_version())
def test_unknown_reset_options_are_refused_and_change_nothing(version):
    """A typo in ``reset(options=...)`` (or ``set_options``) raises naming the key and the env's
    options, in ``set_knobs``'s wording, before the env changes: the episode under way goes on as
    its untouched twin's does. PettingZoo's probe ``{"options": 1}`` is accepted."""
    module = load(version)
    env, twin = module.parallel_env(**SHORT), module.parallel_env(**SHORT)
    env.reset(seed=0)
    twin.reset(seed=0)
    options = list(type(env).reset_options)
    with pytest.raises(ValueError) as error:
        env.reset(seed=1, options={"box_at_door_probabilty": 0.5})
    assert str(error.value) == f"options: 'box_at_door_probabilty' is not an option of this env; its options are {options}"
    actions = actions_for(env, env.possible_agents)
    mine, theirs = env.step(actions)[0], twin.step(actions)[0]
    assert all(mine[a].tobytes() == theirs[a].tobytes() for a in env.possible_agents)
    env.reset(seed=0, options={"options": 1})
    if hasattr(module, "vector_env"):
        vec = module.vector_env(num_envs=2, **SHORT)
        first, _ = vec.reset(seed=0)
        for bad, message in (({"box_at_door_probabilty": 0.5}, str(error.value)), ("x", "options: must be a dict (or None), got str 'x'")):
            for call in (lambda: vec.set_options(bad), lambda: vec.reset(seed=1, options=bad)):
                with pytest.raises(ValueError) as error:
                    call()
                assert str(error.value) == message
        assert vec._options is None  # unchanged by the refusals, and so are the arenas:
        assert vec.reset(seed=0)[0].tobytes() == first.tobytes()


# --- planted violations: the checks can fail ---------------------------------------------------------


def planted(version: str, **methods):
    """``make()`` for a subclass of the version's env class with ``methods`` replaced (frames on)."""
    cls = type(load(version).parallel_env(**SHORT))
    broken = type(f"Broken{cls.__name__}", (cls,), methods)
    return lambda: broken(render_mode="rgb_array", **SHORT)


@pytest.mark.parametrize("version", each_version())
def test_an_env_whose_reset_ignores_its_seed_fails_the_determinism_check(version):
    def reset(self, seed=None, options=None):
        return super(type(self), self).reset(seed=None, options=options)  # forgets the seed

    make = planted(version, reset=reset)
    with pytest.raises(AssertionError):
        check_same_seed_same_trajectory(make)
    check_same_seed_same_trajectory(lambda: load(version).parallel_env(**SHORT))  # the real env passes


@pytest.mark.parametrize("version", each_version())
def test_an_env_that_words_call_reset_first_its_own_way_fails_the_guard_check(version):
    def _require_reset(self, what):
        if self.arena is None:
            raise RuntimeError(f"{what}: call reset() first")

    make = planted(version, _require_reset=_require_reset)
    with pytest.raises(AssertionError):
        check_guards_before_reset(make())
