"""The MDP model of marl.mdp: from arrays (terminal states, masks, labels, the full shape kept), copies,
.npz files (round trips with empty last rows and odd labels, bad paths, never unpickling), and its
own checks of P, R, gamma, masks, labels and policies, message by message."""

from __future__ import annotations

import numpy as np
import pytest

from marl.mdp import MDP
from mdp_cases import small_parts, two_state

def masked_with_terminal_last() -> MDP:
    # three states, two actions; state 0's action 1 is masked; state 2 (the last) is terminal,
    # so the last rows of P are empty and nothing moves into state 1 from state 2.
    P = np.zeros((2, 3, 3))
    P[0, 0, 1], P[0, 1, 2] = 1.0, 1.0
    P[1, 1, 0] = 1.0
    mask = np.array([[True, False], [True, True], [True, True]])
    return MDP.from_arrays(P, np.array([[1.0, 0.0], [0.5, 2.0], [7.0, 7.0]]), 0.9, terminal=np.array([False, False, True]),
                           action_mask=mask, state_labels=["a", "b", "end"], action_labels=["go", "back"])


def test_from_arrays_keeps_terminal_mask_and_labels_and_the_full_shape():
    mdp = masked_with_terminal_last()
    assert mdp.P.shape == (6, 3) and mdp.P.dtype == np.float64
    assert list(mdp.terminal) == [False, False, True]
    assert mdp.action_mask.tolist() == [[True, False], [True, True], [True, True]]
    assert mdp.state_labels == ["a", "b", "end"] and mdp.action_labels == ["go", "back"]
    copy = mdp.with_gamma(0.5)
    assert copy.gamma == 0.5 and list(copy.terminal) == [False, False, True]
    assert copy.action_mask.tolist() == mdp.action_mask.tolist()
    assert copy.state_labels == ["a", "b", "end"] and copy.action_labels == ["go", "back"]
    assert (copy.P != mdp.P).nnz == 0 and np.array_equal(copy.R, mdp.R)


@pytest.mark.parametrize("P, R, message", [
    (np.zeros((1, 2, 3)), np.zeros(2),
     "P: every action's matrix must be square and of the same shape (2, 2); action 0 has (2, 3)"),
    ("P", np.zeros(2), "P: must be an (A, S, S) array or a non-empty list of A (S, S) matrices, got str"),
    ([np.eye(2), np.eye(2)], [np.eye(2)], "R: a per-transition reward needs 2 matrices of shape (2, 2), one per action"),
    ([np.eye(2)], [np.eye(3)], "R: a per-transition reward needs 1 matrices of shape (2, 2), one per action"),
    ([np.eye(2)], [], "R: must be an (A, S, S) array or a non-empty list of A (S, S) matrices, got list"),
])
def test_from_arrays_names_what_is_wrong(P, R, message):
    with pytest.raises(ValueError) as error:
        MDP.from_arrays(P, R, 0.9)
    assert str(error.value) == message


# --- files -----------------------------------------------------------------------------------------


class Odd:
    """A label that is no Python literal: stored as its text."""

    def __repr__(self):
        return "<odd>"

    def __str__(self):
        return "odd one"


def test_save_and_load_round_trip_with_empty_last_rows_and_odd_labels(tmp_path):
    from marl.mdp import load

    mdp = masked_with_terminal_last()
    mdp = MDP(mdp.P, mdp.R, mdp.gamma, mdp.terminal, [Odd(), (1, 2), "end"], mdp.action_labels, mdp.action_mask)
    back = load(mdp.save(tmp_path / "m.npz"))
    assert back.P.shape == (6, 3) and (back.P != mdp.P).nnz == 0
    assert back.state_labels == ["odd one", (1, 2), "end"] and back.action_labels == ["go", "back"]
    assert list(back.terminal) == [False, False, True] and back.action_mask.tolist() == mdp.action_mask.tolist()


def test_save_and_load_keep_the_shape_when_no_move_enters_the_last_state(tmp_path):
    from marl.mdp import load

    P = np.zeros((1, 3, 3))
    P[0, 0, 1], P[0, 1, 0], P[0, 2, 0] = 1.0, 1.0, 1.0  # nothing moves into state 2
    mdp = MDP.from_arrays(P, np.array([1.0, 2.0, 3.0]), 0.5)
    back = load(mdp.save(tmp_path / "m.npz"))
    assert back.P.shape == (3, 3) and (back.P != mdp.P).nnz == 0


def test_save_and_load_name_the_bad_path(tmp_path):
    from marl.mdp import load

    with pytest.raises(ValueError) as error:
        two_state().save(tmp_path / "m.json")
    assert str(error.value) == f"path: an MDP file must end in .npz, got {str(tmp_path / 'm.json')!r}"
    with pytest.raises(ValueError) as error:
        load(tmp_path / "none.npz")
    assert str(error.value) == f"path: no such MDP file {str(tmp_path / 'none.npz')!r}"
    other = tmp_path / "other.npz"
    np.savez(other, meta=np.array('{"format": "something else"}'))
    with pytest.raises(ValueError) as error:
        load(other)
    assert str(error.value) == f"path: {str(other)!r} is not a 'marl-arena mdp v1' file (format 'something else')"


def _damaged(path, kind):
    """Write into ``path`` an MDP file damaged as ``kind`` says."""
    good = two_state().save(path.with_name("good.npz")).read_bytes()
    if kind == "truncated":
        path.write_bytes(good[: len(good) // 2])
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "garbage":
        path.write_bytes(np.random.default_rng(0).bytes(300))
    elif kind == "unrelated":
        np.savez(path, x=np.arange(3))
    else:
        path.write_bytes(good)
        with np.load(path) as f:
            arrays = dict(f)
        if kind == "inconsistent":
            arrays["indptr"] = arrays["indptr"][::-1].copy()
        elif kind == "missing":
            del arrays["R"]
        elif kind == "bad-meta":
            arrays["meta"] = np.array("{not json")
        np.savez(path, **arrays)


@pytest.mark.parametrize("kind, reason", [
    ("truncated", "it is not a zip archive, as every .npz file is (empty, truncated or another kind of file)"),
    ("empty", "it is not a zip archive, as every .npz file is (empty, truncated or another kind of file)"),
    ("garbage", "it is not a zip archive, as every .npz file is (empty, truncated or another kind of file)"),
    ("unrelated", "it has no 'meta' entry (its entries are ['x'])"),
    ("missing", "the entries ['R'] are missing"),
    ("inconsistent", "its arrays do not make an MDP (ValueError: index pointer should start with 0)"),
    ("bad-meta", "JSONDecodeError: Expecting property name enclosed in double quotes: line 1 column 2 (char 1)"),
])
def test_load_names_the_path_of_a_damaged_file_and_what_is_wrong(tmp_path, kind, reason):
    from marl.mdp import load

    path = tmp_path / f"{kind}.npz"
    _damaged(path, kind)
    with pytest.raises(ValueError) as error:
        load(path)
    assert str(error.value) == f"path: {str(path)!r} is not a readable 'marl-arena mdp v1' file: {reason}"


def test_load_never_unpickles(tmp_path):
    from marl.mdp import load

    path = two_state().save(tmp_path / "m.npz")
    with np.load(path) as f:
        arrays = dict(f)
    arrays["R"] = np.array([[1.0, 0.0], [3.0, object()]], dtype=object)  # a pickled array in an MDP file
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match="allow_pickle"):
        load(path)


# --- the MDP's own checks, message by message -----------------------------------------------------


def _bad_cases():
    import scipy.sparse as sp

    P, _ = small_parts()
    rows = lambda data: sp.csr_array(np.array(data))  # noqa: E731
    return [
        (dict(R=np.zeros((0, 2))), "R: must be a 2-d array of shape (n_states, n_actions) with both >= 1, got shape (0, 2)"),
        (dict(R=np.zeros((2, 0))), "R: must be a 2-d array of shape (n_states, n_actions) with both >= 1, got shape (2, 0)"),
        (dict(R=np.zeros(2)), "R: must be a 2-d array of shape (n_states, n_actions) with both >= 1, got shape (2,)"),
        (dict(gamma=True), "gamma: must be a number in [0, 1], got True"),
        (dict(gamma="0.5"), "gamma: must be a number in [0, 1], got '0.5'"),
        (dict(gamma=1.01), "gamma: must be a number in [0, 1], got 1.01"),
        (dict(gamma=-0.01), "gamma: must be a number in [0, 1], got -0.01"),
        (dict(terminal=np.array([1, 0])), "terminal: must be a bool array of shape (2,), got int64 (2,)"),
        (dict(terminal=np.array([True])), "terminal: must be a bool array of shape (2,), got bool (1,)"),
        (dict(action_mask=np.ones((2, 2), dtype=int)), "action_mask: must be a bool array of shape (2, 2), got int64 (2, 2)"),
        (dict(action_mask=np.ones((2, 1), dtype=bool)), "action_mask: must be a bool array of shape (2, 2), got bool (2, 1)"),
        (dict(action_mask=np.array([[True, True], [False, False]]), state_labels=["s", "t"]),
         "action_mask: every non-terminal state needs an action; state 't' has none"),
        (dict(R=np.array([[np.inf, 0.0], [0.0, 0.0]])), "R: every expected reward must be a finite number"),
        (dict(state_labels=["a"]), "state_labels: need 2 labels, got 1"),
        (dict(action_labels=["x", "y", "z"]), "action_labels: need 2 labels, got 3"),
        (dict(P=np.eye(4, 2)), "P: must be a scipy.sparse matrix of shape (4, 2), got ndarray"),
        (dict(P=sp.csr_array(np.ones((3, 2)))), "P: shape must be (n_states * n_actions, n_states) = (4, 2) to match R, got (3, 2)"),
        (dict(P=rows([[np.nan, 1.0], [0, 1.0], [0.5, 0.5], [0, 1.0]])), "P: every probability must be a finite number"),
        (dict(P=rows([[1.5, -0.5], [0, 1.0], [0.5, 0.5], [0, 1.0]])), "P: probabilities must lie in [0, 1], got values in [-0.5, 1.5]"),
        (dict(P=rows([[1.0, 0], [0, 1.0], [0.5, 0.5], [0, 0.9]]), state_labels=["s", "t"], action_labels=["x", "y"]),
         "P: rows must sum to 1 within 1e-09; the row of state 't', action 'y' sums to 0.9 (1 bad rows in all)"),
        (dict(terminal=np.array([False, True])),
         "P: a terminal state's row must be empty (sum 0) within 1e-09; the row of state 1, action 0 sums to 1 (2 bad rows in all)"),
    ]


@pytest.mark.parametrize("index", range(21))
def test_mdp_refuses_bad_parts_by_name(index):
    P, R = small_parts()
    kwargs, message = _bad_cases()[index]
    args = dict(P=P, R=R, gamma=0.5)
    args.update(kwargs)
    with pytest.raises(ValueError) as error:
        MDP(**args)
    assert str(error.value) == message


def test_mdp_accepts_the_edges_and_keeps_what_it_is_given():
    import scipy.sparse as sp

    P, R = small_parts()
    for gamma in (0, 1.0, np.float32(0.5)):
        assert type(MDP(P, R, gamma).gamma) is float
    # a masked action's entries are ignored and stored as 0; a terminal's actions all exist
    mask = np.array([[True, False], [True, True]])
    mdp = MDP(P, np.array([[1.0, 9.0], [0.0, 2.0]]), 0.5, action_mask=mask)
    assert mdp.R.tolist() == [[1.0, 0.0], [0.0, 2.0]] and mdp.P[1].nnz == 0 and mdp.P.nnz == 4
    assert mdp.action_mask is not mask and mask.tolist() == [[True, False], [True, True]]  # the caller's mask is copied
    assert mdp.R_masked.tolist() == [[1.0, -np.inf], [0.0, 2.0]]
    duplicated = sp.coo_array((np.array([0.5, 0.5, 1.0, 0.5, 0.5, 1.0]), (np.array([0, 0, 1, 2, 2, 3]), np.array([0, 0, 1, 0, 1, 1]))), shape=(4, 2))
    summed = MDP(duplicated.tocsr(), R, 0.5)
    assert summed.P[0, 0] == 1.0 and summed.P.has_canonical_format
    zeros = sp.csr_array((np.array([1.0, 0.0, 1.0, 0.5, 0.5, 1.0]), np.array([0, 1, 1, 0, 1, 1]), np.array([0, 2, 3, 5, 6])), shape=(4, 2))
    assert MDP(zeros, R, 0.5).P.nnz == 5  # a stored zero is dropped
    assert MDP(P, R, 0.5).state_labels == [0, 1] and MDP(P, R, 0.5).action_labels == [0, 1]


@pytest.mark.parametrize("policy, message", [
    (np.array([0, 1.0]), "policy: must be an integer array of shape (2,), got float64 (2,)"),
    (np.array([0]), "policy: must be an integer array of shape (2,), got int64 (1,)"),
    (np.array([0, 2]), "policy: actions must lie in [0, 1], got values in [0, 2]"),
    (np.array([-1, 0]), "policy: actions must lie in [0, 1], got values in [-1, 0]"),
    (np.array([1, 0]), "policy: state 's' takes action 'y', which its action_mask forbids"),
])
def test_check_policy_names_what_is_wrong(policy, message):
    P, R = small_parts()
    mdp = MDP(P, R, 0.5, state_labels=["s", "t"], action_labels=["x", "y"], action_mask=np.array([[True, False], [True, True]]))
    with pytest.raises(ValueError) as error:
        mdp.check_policy(policy)
    assert str(error.value) == message
    assert mdp.check_policy(np.array([0, 1], dtype=np.int32)).dtype == np.int64
    np.testing.assert_array_equal(mdp.policy_rows(np.array([0, 1])), [0, 3])
