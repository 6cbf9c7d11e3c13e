"""A hide-and-seek env (v0, v1, v2, and v1's vector env) pickles and deep-copies at any point of an
episode, and the copy plays on.

Frozen seekers and locked boxes are kinematic and their drive / floor-friction joints are out of
the space (``Arena.pin_agents`` / ``freeze_box`` with ``rigid=True``): joints between two bodies
that are not dynamic, which pymunk refuses to build, so unpickling such an env once failed ("At
least one of the two bodies attached to a constraint must be DYNAMIC"). A copy now keeps those
joints as descriptions (:mod:`marl.joints`) and builds them when the body is released.

What replays to the bit, and what cannot (measured):

- A copy made before ``reset`` or right after it (seekers frozen, no step taken yet) replays the
  original's whole episode to the bit, through the end of preparation where the copy builds its
  seekers' drives: nothing of Chipmunk's state is lost when no step has run.
- A copy made after some steps does not in general: pymunk pickles neither a body's bias velocity
  (Chipmunk's ``v_bias`` / ``w_bias``, the last solve's position correction, applied at the next
  position update) nor a joint's accumulated impulse (``jAcc``, the solver's warm start;
  ``Constraint.impulse`` is read-only). Hide-and-seek drives its agents with ``catch_up=True``, so
  the drives leave a bias: the copy's agents drift up to ~1 mm from the original's in the first
  step (zeroing the original's bias before copying, as an experiment, left 3e-9 m, the warm
  starts). The warehouse replays exactly (tests/test_chipmunk_helper.py) because its drives run
  with ``catch_up=False`` (bias 0). So for mid-episode copies the test asserts what holds: the
  public state is the same right after copying, the copy runs to the same time limit, its
  outputs keep the API's shapes and spaces, and its joints are the original's (same fields).
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from envs import hide_and_seek_v0, hide_and_seek_v1, hide_and_seek_v2
from marl.joints import DetachedJoint

MODULES = {"v0": hide_and_seek_v0, "v1": hide_and_seek_v1, "v2": hide_and_seek_v2}
COPIES = {"pickle": lambda env: pickle.loads(pickle.dumps(env)), "deepcopy": copy.deepcopy}
POINTS = ("before reset", "preparation", "locked by hiders", "locked by seekers", "unlocked", "mid-play")
IDLE = np.array([1, 1, 1, 0, 0])
STATE = ("agent_positions", "agent_headings", "box_positions", "box_angles", "box_locks", "holding", "step_count",
         "in_preparation", "sees_agents", "sees_boxes")  # fmt: skip


def random_actions(env, rng) -> dict:
    return {agent: rng.integers(0, env.action_space(agent).nvec) for agent in env.agents}


def same(x, y) -> bool:
    if isinstance(x, dict):
        return x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
    if isinstance(x, np.ndarray):
        return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
    return type(x) is type(y) and x == y


def joint_fields(joint) -> tuple:
    """A drive's or friction joint's class and settable numbers (its bodies are each env's own)."""
    names = ("max_force", "max_bias", "error_bias", "collide_bodies", "anchor_a", "anchor_b", "phase", "ratio")
    kind = joint.kind if isinstance(joint, DetachedJoint) else type(joint)
    return (kind.__name__, *(tuple(getattr(joint, n)) if n.startswith("anchor") else getattr(joint, n) for n in names if hasattr(joint, n)))


def joints(env) -> list:
    arena = env.arena
    return [joint_fields(j) for j in arena.drives] + [joint_fields(j) for pair in arena.box_frictions for j in pair]


def played_to(module, point: str):
    """An env of ``module`` played to ``point`` (one hider, one seeker, one box; 30 steps)."""
    if point in ("before reset", "preparation", "mid-play"):
        env = module.parallel_env(n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.4, max_cycles=30)
        if point == "before reset":
            return env
        env.reset(seed=1)
        rng = np.random.default_rng(0)
        for _ in range(3 if point == "preparation" else 15):
            env.step(random_actions(env, rng))
        assert env.in_preparation == (point == "preparation") and bool(env.arena.pinned) == env.in_preparation
        return env
    team = "seeker" if point == "locked by seekers" else "hider"
    me, other = f"{team}_0", "seeker_0" if team == "hider" else "hider_0"
    env = module.parallel_env(n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.0, max_cycles=30)
    env.reset(seed=0, options={"agent_positions": {me: (2.0, 8.0), other: (8.5, 8.5)}, "agent_headings": {me: 0.0},
                               "box_positions": [[2.8, 8.0]], "box_angles": [0.0]})  # fmt: skip
    push, lock = np.array([2, 1, 1, 0, 0]), np.array([2, 1, 1, 0, 1])
    for action in (push, push, lock, push):  # pushed, then locked while pushed (its joints leave the space)
        env.step({me: action, other: IDLE})
    assert env.box_locks == [team]
    if point == "unlocked":
        unlock = np.array([1, 1, 1, 0, 1 if module is hide_and_seek_v0 else 2])  # v0 toggles; v1 holds 2
        for _ in range(1 if module is hide_and_seek_v0 else env.config.unlock_steps):
            env.step({me: unlock, other: IDLE})
        assert env.box_locks == [None]
    return env


def play_out(env, rng) -> list:
    out = []
    while env.agents:
        out.append(env.step(random_actions(env, rng)))
    return out


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("point", POINTS)
@pytest.mark.parametrize("version", MODULES)
def test_a_copy_at_any_point_plays_on(version, point, how):
    env = played_to(MODULES[version], point)
    copied = COPIES[how](env)
    if point == "before reset":
        env.reset(seed=2), copied.reset(seed=2)
    for name in STATE:
        assert same(getattr(copied, name), getattr(env, name)), name
    assert copied.arena.pinned == env.arena.pinned and joints(copied) == joints(env)
    assert [b.body_type for b in copied.arena.space.bodies] == [b.body_type for b in env.arena.space.bodies]
    original, copy_out = play_out(env, np.random.default_rng(5)), play_out(copied, np.random.default_rng(5))
    assert len(copy_out) == len(original) and copied.step_count == env.step_count  # the same time limit
    for observations, rewards, terminations, truncations, infos in copy_out:
        assert observations.keys() == rewards.keys() == truncations.keys() == infos.keys()
        for agent, observation in observations.items():
            assert copied.observation_space(agent).contains(observation)
            assert np.isfinite(rewards[agent])
    assert all(copy_out[-1][3].values())  # truncated at the time limit, as the original
    assert joints(copied) == joints(env)  # every joint back in its place, built as the original's
    assert not any(isinstance(j, DetachedJoint) for j in copied.arena.drives)  # the seekers got real drives back


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("when", ["before reset", "after reset"])
@pytest.mark.parametrize("version", MODULES)
def test_a_copy_before_any_step_replays_the_episode_to_the_bit(version, when, how):
    """Frozen seekers from the start: the copy builds their drives at the end of preparation and
    plays every step as the original does (see the module docstring for later copies)."""
    env = MODULES[version].parallel_env()
    if when == "after reset":
        env.reset(seed=4)
        assert env.arena.pinned and env.in_preparation
    copied = COPIES[how](env)
    if when == "before reset":
        env.reset(seed=4), copied.reset(seed=4)
    rng, rng_copy = np.random.default_rng(7), np.random.default_rng(7)
    steps = 0
    while env.agents:
        result, result_copy = env.step(random_actions(env, rng)), copied.step(random_actions(copied, rng_copy))
        assert all(same(x, y) for x, y in zip(result, result_copy)), f"step {steps}"
        steps += 1
    assert not copied.agents and steps == env.config.max_cycles and not env.arena.pinned


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("when", ["before reset", "after reset", "mid-play"])
def test_the_vector_env_pickles_and_deep_copies(when, how):
    vector = hide_and_seek_v1.vector_env(4, max_cycles=30)
    rng = np.random.default_rng(0)
    nvec = vector.single_action_space.nvec
    if when != "before reset":
        vector.reset(seed=0)
    for _ in range(12 if when == "mid-play" else 0):
        vector.step(rng.integers(0, nvec, size=(vector.num_envs, len(nvec))))
    copied = COPIES[how](vector)
    if when == "before reset":
        vector.reset(seed=0), copied.reset(seed=0)
    for original_arena, copied_arena in zip(vector.envs, copied.envs):
        for name in STATE:
            assert same(getattr(copied_arena, name), getattr(original_arena, name)), name
    for step in range(70):  # past the autoresets of every arena
        actions = rng.integers(0, nvec, size=(vector.num_envs, len(nvec)))
        result, result_copy = vector.step(actions), copied.step(actions)
        assert result_copy[0].shape == result[0].shape and np.all(np.isfinite(result_copy[1]))
        if when != "mid-play":  # no step taken before the copy: it replays to the bit (module docstring)
            for x, y in zip(result[:4], result_copy[:4]):
                assert x.tobytes() == y.tobytes(), f"step {step}"
    assert [e.step_count for e in copied.envs] == [e.step_count for e in vector.envs]
