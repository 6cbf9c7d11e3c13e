"""The lock rule of hide-and-seek (v0 and v1): a lock freezes the box where it is at the *start* of
the step in which it is taken, so the box moves not at all in that step nor after it while it stays
locked (docs/envs/hide_and_seek.md, "Lock rule"). Before issue 31 a box locked while pushed still slid
and turned through that step (Chipmunk's leftover bias velocity): the recorded v0 episode in
``tests/data/hide_and_seek_v0_locked_box_turns.json`` (from a 60k-step soak of random play) showed box 0
move 5 mm and turn 0.016 rad between steps 73 and 74, and then be locked."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from envs import hide_and_seek_v0, hide_and_seek_v1

REPRO = Path(__file__).parent / "data" / "hide_and_seek_v0_locked_box_turns.json"


def poses(env) -> np.ndarray:
    return np.column_stack([env.box_positions, env.box_angles])


def test_the_recorded_v0_episode_locks_its_boxes_where_they_stand():
    record = json.loads(REPRO.read_text())
    env = hide_and_seek_v0.parallel_env(**record["kwargs"])
    env.reset(seed=record["reset_seed"])
    locked_in_step = {}
    for step, actions in enumerate(record["actions"]):
        before, locks_before = poses(env), list(env.box_locks)
        env.step({agent: np.array(action) for agent, action in actions.items()})
        for box, (was, now) in enumerate(zip(locks_before, env.box_locks)):
            if now is not None and was in (None, now):  # locked at the end of this step
                assert poses(env)[box].tobytes() == before[box].tobytes(), (step, box, poses(env)[box] - before[box])
                if was is None:
                    locked_in_step.setdefault(box, step)
    assert locked_in_step.get(0) == 74  # the recorded lock of the pushed, turning box


@pytest.mark.parametrize("module", [hide_and_seek_v0, hide_and_seek_v1], ids=["v0", "v1"])
def test_a_box_locked_while_pushed_stops_dead_in_that_step(module):
    env = module.parallel_env(n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.0, max_cycles=20)
    env.reset(seed=0, options={"agent_positions": {"hider_0": (2.0, 8.0), "seeker_0": (8.5, 8.5)}, "agent_headings": {"hider_0": 0.0},
                               "box_positions": [[2.8, 8.0]], "box_angles": [0.0]})
    push, idle = np.array([2, 1, 1, 0, 0]), np.array([1, 1, 1, 0, 0])
    for _ in range(6):  # pushed east at full speed
        before = poses(env)
        env.step({"hider_0": push, "seeker_0": idle})
    assert poses(env)[0, 0] - before[0, 0] > 0.4
    lock = push.copy()
    lock[4] = 1
    for step in range(4):  # lock (v0: the press) while still pushing, and push on
        before = poses(env)
        env.step({"hider_0": lock if step == 0 else push, "seeker_0": idle})
        assert env.box_locks == ["hider"]
        assert poses(env).tobytes() == before.tobytes(), poses(env) - before
