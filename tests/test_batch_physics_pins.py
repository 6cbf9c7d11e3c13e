"""marl.batch_physics under the velocity drive: one arena's pins changing leaves the pins of the arenas
after it held (the C loop's copy of the pins is refreshed arena by arena, each in its own rows)."""

from __future__ import annotations

import numpy as np
import pytest

from marl import chipmunk_helper, floorplan
from marl.arena import AgentSpec, Arena
from marl.batch_physics import BatchPhysics

pytestmark = pytest.mark.skipif(not chipmunk_helper.available(), reason="the C helper cannot be built here")

K, N = 3, 2
PLAN = ["........", "........", "........", "........"]


def make_arena(k: int) -> Arena:
    arena = Arena(floorplan.parse(PLAN), dt=0.03)
    for i in range(N):
        arena.add_agent(floorplan.cell_centre((1 + 2 * i, k + 2)), AgentSpec())
    return arena


def play(compiled: bool) -> tuple[list[np.ndarray], list[list[bool]]]:
    """Arena 1 pins its agent 0 at step 2; arena 0 pins its agent 1 at step 5 and lets it go at step 8
    (arena 1's pin unchanged); every agent is pushed east at 1 m/s throughout."""
    physics = BatchPhysics(K, N, compiled=compiled)
    arenas = [make_arena(k) for k in range(K)]
    for k, arena in enumerate(arenas):
        physics.bind(k, arena)
    trace, ready = [], []
    for step in range(11):
        if step == 2:
            arenas[1].pin_agents([0])
        if step == 5:
            arenas[0].pin_agents([1])
        if step == 8:
            arenas[0].unpin_agents()
        physics.drive_with_velocity(np.tile([1.0, 0.0], (K * N, 1)), 3)
        ready.append([arena.raw_drive_ready(velocity=True) for arena in arenas])
        trace.append(np.array([[*b.position, *b.velocity] for a in arenas for b in a.bodies]))
    return trace, ready


def test_a_pin_change_in_one_arena_keeps_the_next_arenas_pins_held():
    fast, ready = play(True)
    assert all(all(r) for r in ready[1:])  # every later step went through the C loop
    reference, _ = play(False)
    for step, (a, b) in enumerate(zip(fast, reference)):
        np.testing.assert_array_equal(a, b, err_msg=f"step {step}")
    held = np.array([trace[N][:2] for trace in fast[2:]])  # arena 1's agent 0 from its pin on
    assert np.abs(held - held[0]).max() < 0.02  # held (it settles back a few mm) while the rest move east
    assert fast[-1][N + 1, 0] - fast[1][N + 1, 0] > 0.5 and fast[-1][0, 0] - fast[1][0, 0] > 0.5
