"""Discrete states for tabular learners, read from an env's observations.

A tabular learner needs a small finite state per agent. An encoder maps one observation
vector to an integer in ``range(n_states)``, using only fields the env documents in its
observation table, so the learner stays a pure function of what the agent observes. Fields
are found by name in the env's ``observation_layout`` (:class:`envs.base.ObservationLayout`)
when the encoder is built, and their positions are saved with it (``to_dict``), so a saved
learner reads its observations the way it was trained to.

Each env's encoder lives in its policy package (``policies/<env>/encoder.py``) and is named
by its players (:mod:`policies.players`); this module finds the one that fits.
"""

from __future__ import annotations

from policies import players


def encoder_from_dict(data: dict):
    """Rebuild an encoder saved with ``to_dict``."""
    data = dict(data)
    kind = data.pop("kind", None)
    known = players.encoders()
    if kind not in known:
        raise ValueError(f"encoder: unknown kind {kind!r}; known kinds are {sorted(known)}")
    return known[kind](**data)


def encoder_for_env(env, **kwargs):
    """The encoder that fits ``env`` (the one its players name)."""
    found = players.players_of(env)
    if found is None or found.encoder is None:
        name = getattr(env, "metadata", {}).get("name")
        raise ValueError(f"env: no tabular state encoder for {name!r}; encoders exist for {sorted(players.encoders())}")
    return found.encoder.for_env(env, **kwargs)
