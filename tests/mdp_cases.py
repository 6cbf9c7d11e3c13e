"""Small hand-checked MDPs that several test_mdp*.py files build on (each with its transitions spelled out)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from marl.mdp import MDP


def two_state() -> MDP:
    # s0: a0 stays (reward 1), a1 -> s1 (reward 0). s1: a0 stays (reward 3), a1 -> s0 (reward 0).
    P = np.array([[[1, 0], [0, 1]], [[0, 1], [1, 0]]], dtype=float)
    return MDP.from_arrays(P, np.array([[1.0, 0.0], [3.0, 0.0]]), 1.0)


def three_states(rewards=((0.3, 0.1), (-0.6, 0.2), (0.45, -0.25)), gamma=0.9, terminal=None) -> MDP:
    """Three states, two actions, every state reachable; ``terminal``: the index of a state made terminal."""
    P = np.array([[[0.1, 0.6, 0.3], [0.5, 0.5, 0.0], [0.0, 0.2, 0.8]],
                  [[0.7, 0.0, 0.3], [0.0, 0.1, 0.9], [0.4, 0.4, 0.2]]])
    if terminal is not None:
        P[:, terminal, :] = 0.0
    mask = None if terminal is None else np.arange(3) == terminal
    return MDP.from_arrays(P, np.array(rewards), gamma, terminal=mask)


def small_parts():
    """``(P, R)`` of a two-state, two-action MDP, P as its (S * A, S) sparse rows."""
    P = sp.csr_array(np.array([[1.0, 0], [0, 1.0], [0.5, 0.5], [0, 1.0]]))
    return P, np.array([[1.0, 0.0], [0.0, 2.0]])


def masked_two() -> MDP:
    """:func:`small_parts` at gamma 0.5, states labelled ``s`` and ``t``, action 1 masked in ``s``."""
    P, R = small_parts()
    return MDP(P, R, 0.5, state_labels=["s", "t"], action_mask=np.array([[True, False], [True, True]]))
