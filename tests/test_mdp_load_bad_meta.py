"""marl.mdp.load on real .npz files whose 'meta' entry is damaged: a meta that is not a JSON object,
labels that are missing, not a list or not Python literals. Every one raises a ValueError that names
the path and says what is wrong (never a bare AttributeError / KeyError / SyntaxError)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from marl.mdp import load
from mdp_cases import two_state

FORMAT = "marl-arena mdp v1"


def _with_meta(path, meta_text: str):
    """A good MDP file at ``path`` whose 'meta' entry is replaced by ``meta_text``."""
    two_state().save(path)
    with np.load(path) as f:
        arrays = dict(f)
    arrays["meta"] = np.array(meta_text)
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("meta_text", ["[1, 2]", '"marl-arena mdp v1"', "7", "null"])
def test_load_names_the_path_when_meta_is_not_a_json_object(tmp_path, meta_text):
    path = _with_meta(tmp_path / "m.npz", meta_text)
    with pytest.raises(ValueError) as error:
        load(path)
    assert str(error.value) == f"path: {str(path)!r} is not a {FORMAT!r} file (format None)"


def test_load_names_the_format_it_found(tmp_path):
    path = _with_meta(tmp_path / "m.npz", json.dumps({"format": "marl-arena mdp v0"}))
    with pytest.raises(ValueError) as error:
        load(path)
    assert str(error.value) == f"path: {str(path)!r} is not a {FORMAT!r} file (format 'marl-arena mdp v0')"


@pytest.mark.parametrize("meta, reason", [
    ({"format": FORMAT}, "KeyError: 'state_labels'"),
    ({"format": FORMAT, "state_labels": ["0", "1"]}, "KeyError: 'action_labels'"),
    ({"format": FORMAT, "state_labels": ["0", "1"], "action_labels": 5}, "TypeError: 'int' object is not iterable"),
])
def test_load_names_the_path_and_the_missing_or_bad_labels(tmp_path, meta, reason):
    path = _with_meta(tmp_path / "labels.npz", json.dumps(meta))
    with pytest.raises(ValueError) as error:
        load(path)
    assert str(error.value) == f"path: {str(path)!r} is not a readable {FORMAT!r} file: {reason}"


def test_load_names_the_path_when_a_label_is_not_a_python_literal(tmp_path):
    path = _with_meta(tmp_path / "syntax.npz", json.dumps({"format": FORMAT, "state_labels": ["(", "1"], "action_labels": ["0", "1"]}))
    with pytest.raises(ValueError) as error:
        load(path)
    message = str(error.value)
    assert message.startswith(f"path: {str(path)!r} is not a readable {FORMAT!r} file: SyntaxError: ")
    assert "None" not in message


def test_load_reads_back_what_a_rewritten_meta_keeps(tmp_path):
    """The labels come from meta (as Python literals); the arrays from the other entries."""
    meta = {"format": FORMAT, "state_labels": ["'left'", "(1, 2)"], "action_labels": ["'stay'", "3"]}
    back = load(_with_meta(tmp_path / "ok.npz", json.dumps(meta)))
    assert back.state_labels == ["left", (1, 2)] and back.action_labels == ["stay", 3]
    np.testing.assert_array_equal(back.R, two_state().R)
    assert (back.P != two_state().P).nnz == 0 and back.gamma == 1.0
