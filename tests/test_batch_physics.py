"""marl.batch_physics with arenas of both kinds in one batch: those the C loops drive and those that
need pymunk's Python layer (a fresh arena's first step, pinned agents under the position drive,
an arena whose catch-up is off). Each arena must play what the Arena API plays alone, to the bit,
in its own rows: a slice off by one arena, a pointer offset by the wrong stride or a substep count
dropped moves some agent somewhere else.
"""

from __future__ import annotations

import numpy as np
import pytest

from marl import chipmunk_helper, floorplan
from marl.arena import AgentSpec, Arena
from marl.batch_physics import BatchPhysics

pytestmark = pytest.mark.skipif(not chipmunk_helper.available(), reason="the C helper cannot be built here")

K, N = 3, 2
PLAN = ["........", "...#....", "........", "........"]


def make_arena(k: int) -> Arena:
    arena = Arena(floorplan.parse(PLAN), dt=0.03)
    for i in range(N):
        arena.add_agent(floorplan.cell_centre((1 + 2 * i, k + 1)), AgentSpec())
    return arena


def play(compiled: bool, velocity: bool, ready_seen: list | None = None, K: int = K) -> list[np.ndarray]:
    """12 steps of K arenas through one BatchPhysics; the agents' positions and velocities after each."""
    physics = BatchPhysics(K, N, compiled=compiled)
    arenas = [make_arena(k) for k in range(K)]
    for k, arena in enumerate(arenas):
        physics.bind(k, arena)
    rng = np.random.default_rng(5)
    trace = []
    for step in range(12):
        if step == 4 and K > 1:  # arena 1 is built anew (a reset): its first step goes through the Arena API
            arenas[1] = make_arena(1)
            physics.bind(1, arenas[1])
        if step == 6 and K > 2:
            arenas[2].pin_agents([0])  # the position drive cannot take a pinned arena to C
        if step == 9 and K > 2:
            arenas[2].unpin_agents()
        if velocity and step == 7:
            arenas[0].drive_with_velocity(np.zeros((N, 2)), catch_up=False)  # catch-up off: not ready
        if velocity:
            physics.drive_with_velocity(rng.uniform(-2.0, 2.0, size=(K * N, 2)), 3)
        else:
            positions = np.array([b.position for a in arenas for b in a.bodies])
            physics.drive_to(positions + rng.uniform(-0.4, 0.4, size=(K * N, 2)), 3)
        if ready_seen is not None:
            ready_seen.append(tuple(physics.arenas[k].raw_drive_ready(velocity) for k in range(K)))
        trace.append(np.array([[*b.position, *b.velocity] for a in arenas for b in a.bodies]))
    return trace


@pytest.mark.parametrize("velocity", [False, True], ids=["position drive", "velocity drive"])
def test_a_batch_of_ready_and_unready_arenas_plays_each_arena_as_the_arena_api_does(velocity, monkeypatch):
    seen = []
    original = Arena.begin_raw_steps

    def recording(arenas, velocity=False):
        ready = original(arenas, velocity)
        seen.append(tuple(ready))
        return ready

    monkeypatch.setattr(Arena, "begin_raw_steps", staticmethod(recording))
    fast = play(True, velocity)
    assert any(all(r) for r in seen) and any(any(r) and not all(r) for r in seen)  # both paths were taken
    reference = play(False, velocity)
    for step, (a, b) in enumerate(zip(fast, reference)):
        np.testing.assert_array_equal(a, b, err_msg=f"step {step}")
    assert np.ptp(reference[-1][:, :2], axis=0).min() > 0.1  # the agents did move apart


@pytest.mark.parametrize("velocity", [False, True], ids=["position drive", "velocity drive"])
def test_a_batch_of_one_arena_plays_it_as_the_arena_api_does(velocity):
    for step, (a, b) in enumerate(zip(play(True, velocity, K=1), play(False, velocity, K=1))):
        np.testing.assert_array_equal(a, b, err_msg=f"step {step}")


def test_the_compiled_path_is_taken_only_where_the_helper_is_and_it_is_asked_for(monkeypatch):
    assert BatchPhysics(1, 1).compiled and BatchPhysics(1, 1, compiled=True).compiled
    assert not BatchPhysics(1, 1, compiled=False).compiled
    monkeypatch.setattr(chipmunk_helper, "available", lambda: False)
    assert not BatchPhysics(1, 1).compiled and not BatchPhysics(1, 1, compiled=True).compiled


def test_bind_refuses_an_arena_of_another_size_naming_both_counts():
    physics = BatchPhysics(2, N + 1)
    with pytest.raises(ValueError, match=rf"^arena: must have {N + 1} agents, got {N}$"):
        physics.bind(0, make_arena(0))
    with pytest.raises(ValueError, match=r"^arena: must have 1 boxes, got 0$"):
        BatchPhysics(1, N, n_boxes=1).bind(0, make_arena(0))
