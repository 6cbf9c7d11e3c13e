"""The warehouse fleet's two paths over a batch of arenas: the compiled kernels and their numpy twins
(``use_compiled=False``) play the same episodes, arena by arena, through autoresets, in fleets
smaller and larger than the neighbour count; the fleet's counters stay integers."""

from __future__ import annotations

import numpy as np
import pytest

from envs import warehouse_v0


def play(use_compiled: bool, steps: int = 70, **kwargs):
    vec = warehouse_v0.vector_env(num_envs=3, max_cycles=25, **kwargs)
    fleet = vec.envs[0]._batch
    fleet.use_compiled = use_compiled
    obs, _ = vec.reset(seed=21)
    rng = np.random.default_rng(21)
    trace = [obs.copy()]
    for _ in range(steps):
        obs, rewards, terminated, truncated, infos = vec.step(rng.integers(0, 5, vec.num_envs))
        trace += [obs.copy(), rewards.copy(), truncated.copy()]
    return trace, fleet


@pytest.mark.parametrize("kwargs, busy", [
    ({"layout": "tiny", "n_robots": 2}, True),  # fewer robots than neighbour slots; parts picked in every arena
    ({"layout": "garment", "n_robots": 6}, False),
], ids=["tiny-2", "garment-6"])
def test_the_numpy_twins_play_the_kernels_episodes_in_every_arena(kwargs, busy):
    fast, fleet = play(True, **kwargs)
    reference, twin = play(False, **kwargs)
    assert fleet.use_compiled and not twin.use_compiled
    assert len(fast) == len(reference)
    for step, (a, b) in enumerate(zip(fast, reference)):
        np.testing.assert_array_equal(a, b, err_msg=f"item {step}")
    np.testing.assert_array_equal(fleet.deliveries, twin.deliveries)
    np.testing.assert_array_equal(fleet.picked, twin.picked)
    if busy:  # every arena picked parts up in its last episode: each arena's rows were played
        assert twin.picked.reshape(3, -1).sum(axis=1).min() > 0


def test_the_fleets_counters_are_integers_and_its_flags_booleans():
    _, fleet = play(True, steps=30, layout="tiny", n_robots=2)
    for name in ("pickup_step", "deliveries", "picked", "cells"):
        assert getattr(fleet, name).dtype == np.int64, name
    assert fleet.loaded.dtype == np.bool_
