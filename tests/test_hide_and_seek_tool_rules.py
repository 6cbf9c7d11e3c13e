"""Hide-and-seek's box verbs at their edges (envs/hide_and_seek/tools.py): a box exactly at
``grab_reach`` is within reach, and a box changes state at most once per step (one locked this
step cannot be unlocked in it, even by an unlock counter already at its last step)."""

import math

import numpy as np

from envs import hide_and_seek_v0, hide_and_seek_v1

IDLE = np.array([1, 1, 1, 0, 0])


def _act(env, **moves):
    """Every agent idle but those named: (grab, lock value)."""
    return {a: np.array([1, 1, 1, *moves[a]]) if a in moves else IDLE for a in env.agents}


def test_a_box_exactly_at_grab_reach_is_within_reach():
    """Sizes that are sums of powers of 2, so the gap is exact: 0.5 m at x = 9.5, a hair more beyond it."""
    env = hide_and_seek_v0.parallel_env(n_boxes=2, agent_radius=0.25, box_size=0.5, grab_reach=0.5)
    for x, holding in ((9.5, 0), (float(np.nextafter(9.5, math.inf)), -1)):
        place = {"hider_0": (x, 8.5), "hider_1": (1.5, 1.5), "seeker_0": (10.5, 1.5), "seeker_1": (2.5, 11.5)}
        env.reset(seed=0, options={"agent_positions": place, "agent_headings": {"hider_0": math.pi},
                                   "box_positions": [(8.5, 8.5), (3.5, 3.5)], "box_angles": [0.0, 0.0]})  # fmt: skip
        assert env._batch.half_extents[0].tolist() == [0.25, 0.25]
        _, _, _, _, infos = env.step(_act(env, hider_0=(1, 0)))
        assert infos["hider_0"]["holding"] == holding


def test_a_box_locked_this_step_is_not_unlocked_in_it():
    """Three hiders round a plank (v1, unlock in 2 steps). hider_2 locks it, then unlocks it while
    hider_1's unlock counter runs on it; hider_0 locks it again while hider_1's counter reaches its
    last step: the lock stands (the box already changed state this step), the count carries on; the
    unlock it gives the step after stands against hider_2's lock in that step."""
    env = hide_and_seek_v1.parallel_env(n_hiders=3, unlock_steps=2)
    place = {"hider_0": (8.5, 7.75), "hider_1": (8.5, 9.25), "hider_2": (9.75, 8.5),
             "seeker_0": (10.5, 1.5), "seeker_1": (2.5, 11.5)}  # fmt: skip
    heads = {"hider_0": 1.5 * math.pi, "hider_1": 0.5 * math.pi, "hider_2": math.pi}
    env.reset(seed=0, options={"agent_positions": place, "agent_headings": heads,
                               "box_positions": [(8.5, 8.5), (3.5, 3.5)], "box_angles": [0.0, 0.0]})  # fmt: skip
    LOCK, UNLOCK = (0, 1), (0, 2)
    steps = [_act(env, hider_2=LOCK), _act(env, hider_2=UNLOCK), _act(env, hider_1=UNLOCK, hider_2=UNLOCK),
             _act(env, hider_0=LOCK, hider_1=UNLOCK)]  # fmt: skip
    seen = []
    for actions in steps:
        _, _, _, _, infos = env.step(actions)
        info = infos["hider_0"]
        seen.append((env.box_locks[0], info["locks_hider"], info["unlocks_hider"]))
    assert seen == [("hider", 1, 0), ("hider", 1, 0), (None, 1, 1), ("hider", 2, 1)]
    assert env._batch.unlock_progress[0, 1] == 2  # hider_1's count ran on, to no effect this step
    # the step after it unlocks the box, and hider_2's lock that step comes too late for it
    _, _, _, _, infos = env.step(_act(env, hider_1=UNLOCK, hider_2=LOCK))
    assert (env.box_locks[0], infos["hider_0"]["locks_hider"], infos["hider_0"]["unlocks_hider"]) == (None, 2, 2)
    env.step(_act(env, hider_2=LOCK))
    assert env.box_locks[0] == "hider"
