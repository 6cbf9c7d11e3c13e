"""marl.mdp.random_mdp: its documented defaults (5 actions, 3 successors, gamma 0.95, seed 0, no
terminal state, rewards in [0, 1]) and its refusals, message by message, for each size argument."""

from __future__ import annotations

import numpy as np
import pytest

from marl.mdp import random_mdp


def _same(a, b) -> bool:
    return (a.shape == b.shape and a.gamma == b.gamma and (a.P != b.P).nnz == 0 and np.array_equal(a.R, b.R)
            and np.array_equal(a.terminal, b.terminal))


def test_random_mdp_defaults_are_the_documented_ones():
    mdp = random_mdp(40)
    assert mdp.shape == (40, 5) and mdp.gamma == 0.95 and not mdp.terminal.any()
    assert mdp.P.shape == (200, 40) and mdp.max_row_nnz <= 3
    assert 0.0 <= mdp.R.min() and mdp.R.max() <= 1.0
    assert _same(mdp, random_mdp(40, 5, 3, gamma=0.95, seed=0, n_terminal=0, reward_range=(0.0, 1.0)))
    assert not _same(mdp, random_mdp(40, seed=1))


def test_random_mdp_default_successor_count_is_three():
    """With many states nearly every row has 3 distinct successors, none has 4."""
    mdp = random_mdp(2000, 1)
    nnz = np.diff(mdp.P.indptr)
    assert nnz.max() == 3 and (nnz == 3).mean() > 0.99


def test_random_mdp_a_generator_seed_is_used_as_is():
    rng = np.random.default_rng(12)
    first = random_mdp(10, 2, 2, seed=rng)
    second = random_mdp(10, 2, 2, seed=rng)  # the same generator, further along
    assert not _same(first, second)
    assert _same(first, random_mdp(10, 2, 2, seed=12))


@pytest.mark.parametrize("kwargs, message", [
    ({"n_states": 0}, "n_states: must be an integer >= 1, got 0"),
    ({"n_states": -3}, "n_states: must be an integer >= 1, got -3"),
    ({"n_states": 4.0}, "n_states: must be an integer >= 1, got 4.0"),
    ({"n_states": 3.5}, "n_states: must be an integer >= 1, got 3.5"),
    ({"n_states": True}, "n_states: must be an integer >= 1, got True"),
    ({"n_states": 4, "n_actions": 0}, "n_actions: must be an integer >= 1, got 0"),
    ({"n_states": 4, "n_actions": 2.0}, "n_actions: must be an integer >= 1, got 2.0"),
    ({"n_states": 4, "n_actions": True}, "n_actions: must be an integer >= 1, got True"),
    ({"n_states": 4, "n_successors": 0}, "n_successors: must be an integer >= 1, got 0"),
    ({"n_states": 4, "n_successors": 1.5}, "n_successors: must be an integer >= 1, got 1.5"),
    ({"n_states": 4, "n_successors": True}, "n_successors: must be an integer >= 1, got True"),
    ({"n_states": 4, "n_terminal": 4}, "n_terminal: must lie in [0, n_states - 1] = [0, 3], got 4"),
    ({"n_states": 4, "n_terminal": 5}, "n_terminal: must lie in [0, n_states - 1] = [0, 3], got 5"),
    ({"n_states": 4, "n_terminal": -1}, "n_terminal: must lie in [0, n_states - 1] = [0, 3], got -1"),
    ({"n_states": 1, "n_terminal": 1}, "n_terminal: must lie in [0, n_states - 1] = [0, 0], got 1"),
])
def test_random_mdp_rejects_bad_sizes_by_name(kwargs, message):
    with pytest.raises(ValueError) as error:
        random_mdp(**kwargs)
    assert str(error.value) == message


def test_random_mdp_accepts_the_edges_of_its_ranges():
    one = random_mdp(1, 1, 1)
    assert one.shape == (1, 1) and one.P[0, 0] == pytest.approx(1.0)
    ends = random_mdp(4, 2, 2, n_terminal=3, seed=np.int64(3))
    assert ends.terminal.tolist() == [False, True, True, True]
    assert random_mdp(np.int64(3), np.int32(2), np.int16(2)).shape == (3, 2)
