"""Hide-and-seek's observation and state vectors field by field (envs/hide_and_seek/observations.py):
on random states of K arenas (agents outside the plan and too fast, so the clipping acts), every
field of the numpy twin is what the module docstring's table says, the compiled kernel gives the
twin's numbers to the bit, one arena's call is its row of the batch's; the state's fields, layout
and bounds as documented."""

import math

import numpy as np
import pytest

from envs.hide_and_seek import kernels
from envs.hide_and_seek.observations import (
    AGENT_COLUMNS, BOX_COLUMNS, PLANK_COLUMNS, STATE_AGENT_COLUMNS, STATE_BOX_COLUMNS, Observer, global_state,
    global_states, observation_layout, observation_space, state_layout, state_space,
)  # fmt: skip

SCALE, SPAN, SPEED, RAY_RANGE, CYCLES, PREP = np.array([12.0, 9.0]), 12.0, 1.7, 5.0, 40, 16


def _random_arenas(rng, K, is_hider, B, R):
    N = len(is_hider)
    lo, hi = -0.4 * SCALE, 1.4 * SCALE  # beyond the position bounds on both sides
    agents = np.concatenate([rng.uniform(lo, hi, (K, N, 2)), rng.uniform(-3 * SPEED, 3 * SPEED, (K, N, 2)),
                             rng.uniform(0, 2 * math.pi, (K, N, 1))], axis=2)  # fmt: skip
    boxes = np.concatenate([rng.uniform(lo, hi, (K, B, 2)), rng.uniform(-3 * SPEED, 3 * SPEED, (K, B, 2)),
                            rng.uniform(-2 * math.pi, 2 * math.pi, (K, B, 1))], axis=2)  # fmt: skip
    return {
        "step_counts": rng.integers(0, CYCLES + 1, K), "agent_state": agents, "headings": rng.uniform(0, 2 * math.pi, (K, N)),
        "holding": rng.integers(-1, max(B, 1), (K, N)), "lock_pressed": rng.random((K, N)) < 0.5,
        "sees_agents": rng.random((K, N, N)) < 0.6, "sees_boxes": rng.random((K, N, B)) < 0.6, "box_state": boxes,
        "lock_team": rng.integers(-1, 2, (K, B)), "rays": rng.uniform(0, 1.3 * RAY_RANGE, (K, N, R)),
    }  # fmt: skip


def _reference(observer, s, k, i):
    """Agent i of arena k's observation, field by field from the docstring's table."""
    layout, is_hider = observer.layout, observer._is_hider
    N, B, team = len(is_hider), observer.n_boxes, 0 if is_hider[i] else 1
    x, v = s["agent_state"][k, :, :2], s["agent_state"][k, :, 2:4]
    row = np.zeros(layout.size)
    own = [is_hider[i], s["step_counts"][k] < PREP, s["step_counts"][k] / CYCLES, *(x[i] / SCALE), *(v[i] / SPEED),
           math.cos(s["headings"][k, i]), math.sin(s["headings"][k, i]), s["holding"][k, i] >= 0,
           s["lock_pressed"][k, i]]  # fmt: skip
    row[: len(own)] = own
    slots = row[layout.slice("agents")].reshape(N - 1, len(AGENT_COLUMNS))
    for slot, j in zip(slots, [j for j in range(N) if j != i]):
        seen = s["sees_agents"][k, i, j]
        slot[:] = [is_hider[j], seen, *((x[j] - x[i]) / SPAN * seen), *((v[j] - v[i]) / SPEED * seen)]
    boxes = row[layout.slice("boxes")].reshape(B, len(BOX_COLUMNS))
    for b, slot in enumerate(boxes):
        seen, lock = s["sees_boxes"][k, i, b], s["lock_team"][k, b]
        bx, bv, turn = s["box_state"][k, b, :2], s["box_state"][k, b, 2:4], observer.symmetry * s["box_state"][k, b, 4]
        slot[:] = [seen, *((bx - x[i]) / SPAN * seen), *((bv - v[i]) / SPEED * seen), math.cos(turn) * seen,
                   math.sin(turn) * seen, (lock == team) * seen, (lock >= 0 and lock != team) * seen]  # fmt: skip
    row[layout.slice("rays")] = s["rays"][k, i] / RAY_RANGE
    return np.clip(row, observer.space.low, observer.space.high)


@pytest.mark.parametrize("n_hiders, n_seekers, B, R, symmetry", [(2, 2, 3, 6, 4), (1, 1, 2, 4, 2), (2, 3, 0, 0, 4)])
def test_every_observation_field_is_the_documented_one_and_the_kernel_is_the_twin(n_hiders, n_seekers, B, R, symmetry):
    is_hider = np.array([True] * n_hiders + [False] * n_seekers)
    N, K = len(is_hider), 4
    observer = Observer(is_hider, B, R, SPAN, SCALE, SPEED, RAY_RANGE, CYCLES, symmetry)
    assert observer.layout.columns("boxes") == (BOX_COLUMNS if symmetry == 4 else PLANK_COLUMNS)
    s = _random_arenas(np.random.default_rng(N + B), K, is_hider, B, R)
    twin = observer.observe_arenas(*(s[key] for key in ("step_counts",)), PREP, *(s[key] for key in list(s)[1:]))
    assert twin.shape == (K, N, observer.layout.size) and twin.dtype == np.float32
    for k in range(K):
        one = observer.observe(int(s["step_counts"][k]), PREP, *(s[key][k] for key in list(s)[1:]))
        assert one.tobytes() == twin[k].tobytes()
        for i in range(N):
            np.testing.assert_allclose(twin[k, i], _reference(observer, s, k, i), rtol=1e-6, atol=1e-6, err_msg=f"{k} {i}")
    assert observer.space.contains(twin[0, 0]) and (twin == observer.space.high).any() and (twin == observer.space.low).any()
    if not kernels.observations.__class__.__name__.endswith("Dispatcher"):
        pytest.skip("numba is not installed: only the numpy twin runs")
    flat = {key: value.reshape(K * value.shape[1], *value.shape[2:]) if value.ndim > 1 else value for key, value in s.items()}
    out = np.full((K * N, observer.layout.size), np.nan, dtype=np.float32)
    observer.fill(out, s["step_counts"], PREP, *(flat[key] for key in list(s)[1:]))
    assert out.tobytes() == twin.reshape(K * N, -1).tobytes()


def test_the_default_observer_and_layout_are_for_square_boxes():
    is_hider = np.array([True, False])
    assert observation_layout(2, 2, 3).columns("boxes") == BOX_COLUMNS
    observer = Observer(is_hider, 2, 3, SPAN, SCALE, SPEED, RAY_RANGE, CYCLES)
    assert observer.symmetry == 4.0 and observer.layout.columns("boxes") == BOX_COLUMNS
    assert observation_layout(2, 2, 3, symmetry=2).columns("boxes") == PLANK_COLUMNS
    space = observation_space(2, 2, 3)
    assert space.dtype == np.float32 and space.low.dtype == np.float32 and space.shape == (observer.layout.size,)


#: The state's documented bounds, per field (positions / plan size, velocities / max_speed).
STATE_BOUNDS = {"team": (0, 1), "x": (-0.5, 1.5), "y": (-0.5, 1.5), "vx": (-2, 2), "vy": (-2, 2), "cos_heading": (-1, 1),
                "sin_heading": (-1, 1), "holding": (0, 1), "cos_sym": (-1, 1), "sin_sym": (-1, 1), "locked_hider": (0, 1),
                "locked_seeker": (0, 1)}  # fmt: skip


def test_the_state_layout_and_its_bounds_are_as_documented():
    N, B = 3, 2
    layout, space = state_layout(N, B), state_space(N, B)
    assert layout.names == ("preparation", "time", "agents", "boxes")
    assert layout.columns("agents") == STATE_AGENT_COLUMNS and layout.columns("boxes") == STATE_BOX_COLUMNS
    assert space.shape == (layout.size,) == (2 + 8 * N + 8 * B,) and space.dtype == np.float32
    for name in ("preparation", "time"):
        assert (space.low[layout.slice(name)].tolist(), space.high[layout.slice(name)].tolist()) == ([0.0], [1.0])
    for block, columns, count in (("agents", STATE_AGENT_COLUMNS, N), ("boxes", STATE_BOX_COLUMNS, B)):
        low, high = space.low[layout.slice(block)].reshape(count, -1), space.high[layout.slice(block)].reshape(count, -1)
        for c, column in enumerate(columns):
            assert (set(low[:, c]), set(high[:, c])) == ({STATE_BOUNDS[column][0]}, {STATE_BOUNDS[column][1]}), column


@pytest.mark.parametrize("symmetry", [4, 2])
def test_every_state_field_is_the_documented_one(symmetry):
    rng = np.random.default_rng(symmetry)
    is_hider = np.array([True, True, False])
    N, B, K = 3, 2, 4
    s = _random_arenas(rng, K, is_hider, B, 0)
    space, layout = state_space(N, B), state_layout(N, B)
    prep, time = s["step_counts"] < PREP, s["step_counts"] / CYCLES
    args = (s["agent_state"], s["headings"], s["holding"], s["box_state"], s["lock_team"])
    states = global_states(space, prep, time, is_hider, *args, SCALE, SPEED, symmetry)
    assert states.shape == (K, layout.size) and states.dtype == np.float32
    for k in range(K):
        one = global_state(space, bool(prep[k]), float(time[k]), is_hider, *(a[k] for a in args), SCALE, SPEED, symmetry)
        assert one.tobytes() == states[k].tobytes()
        a, box, lock = s["agent_state"][k], s["box_state"][k], s["lock_team"][k]
        heading, turn = s["headings"][k], symmetry * box[:, 4]
        agents = [[is_hider[i], *(a[i, :2] / SCALE), *(a[i, 2:4] / SPEED), math.cos(heading[i]), math.sin(heading[i]),
                   s["holding"][k, i] >= 0] for i in range(N)]  # fmt: skip
        boxes = [[*(box[b, :2] / SCALE), *(box[b, 2:4] / SPEED), math.cos(turn[b]), math.sin(turn[b]), lock[b] == 0, lock[b] == 1]
                 for b in range(B)]  # fmt: skip
        expected = np.clip(np.concatenate([[prep[k], time[k]], np.ravel(agents), np.ravel(boxes)]), space.low, space.high)
        np.testing.assert_allclose(states[k], expected, rtol=1e-6, atol=1e-6)
    assert (states == space.high).any() and (states == space.low).any()  # the clip acted both ways
