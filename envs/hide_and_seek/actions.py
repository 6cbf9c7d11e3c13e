"""The action space of hide-and-seek: ``MultiDiscrete([3, 3, 3, 2, L])`` (drive x, drive y, turn, grab, lock).

``L`` is 2 under v0's toggling lock (0 nothing, 1 press) and 3 under v1's
``hold_to_unlock`` rule (0 nothing, 1 lock, 2 unlock); the meaning of each component is
in the env's module docstring. :func:`as_action` turns whatever a user passed for one agent
into its 5 integers, or None when it is not an action; :func:`sampled_rows` and
:func:`checked_rows` turn an action dict into rows (fast for sampled actions, with an error
that names the agent otherwise); :func:`drive_velocities` turns action
rows into the drive's commanded velocities (for one arena or a batch of them).
"""

from __future__ import annotations

import numpy as np

#: v0's action space; v1's last component has 3 values.
ACTION_NVEC = np.array([3, 3, 3, 2, 2], dtype=np.int64)
#: The action that does nothing: no drive, no turn, no grab, no lock.
IDLE = np.array([1, 1, 1, 0, 0], dtype=np.int64)
#: Values of the lock component under ``hold_to_unlock``.
NO_LOCK, LOCK, UNLOCK = 0, 1, 2


def action_nvec(lock_rule: str) -> np.ndarray:
    """The MultiDiscrete sizes under ``lock_rule``."""
    return np.array([3, 3, 3, 2, 2 if lock_rule == "toggle" else 3], dtype=np.int64)


def as_action(action, nvec: np.ndarray = ACTION_NVEC) -> np.ndarray | None:
    """The 5 integers of a MultiDiscrete(``nvec``) action, or None when ``action`` is not one."""
    if isinstance(action, np.ndarray):
        array = action
    elif isinstance(action, (list, tuple)):
        try:
            array = np.asarray(action)
        except (TypeError, ValueError):
            return None
    else:
        return None
    if array.shape != (5,):
        return None
    if array.dtype == np.bool_ or not (np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)):
        return None
    if np.issubdtype(array.dtype, np.floating):
        if not np.all(np.isfinite(array)) or not np.all(array == np.round(array)):
            return None
    row = array.astype(np.int64)
    if (row < 0).any() or (row >= nvec).any():
        return None
    return row


def sampled_rows(actions: dict, agents, nvec: np.ndarray) -> np.ndarray | None:
    """(N, 5) rows in ``agents`` order when every agent acts with an in-range integer array
    (as sampled from the action space: the common case, checked cheaply); else None."""
    if len(actions) != len(agents):
        return None
    rows = [actions.get(agent) for agent in agents]
    for row in rows:
        if type(row) is not np.ndarray or row.dtype.kind not in "iu" or row.shape != (5,):
            return None
    commands = np.array(rows, dtype=np.int64)
    return None if np.count_nonzero((commands < 0) | (commands >= nvec)) else commands


def checked_rows(actions: dict, agent_index: dict, nvec: np.ndarray) -> np.ndarray:
    """(N, 5) rows of an action dict whose keys are known agents (rows in ``agent_index`` order);
    a value that is not an action raises ValueError naming its agent and the allowed values."""
    commands = np.empty((len(agent_index), 5), dtype=np.int64)
    for agent, action in actions.items():
        row = as_action(action, nvec)
        if row is None:
            raise ValueError(
                f"actions[{agent!r}]: must be 5 integers in MultiDiscrete({nvec.tolist()}) "
                f"(drive x, drive y, turn, grab, lock), got {action!r}"
            )
        commands[agent_index[agent]] = row
    return commands


def drive_velocities(commands: np.ndarray, max_speed: float) -> np.ndarray:
    """(..., 2) commanded velocities of (..., 5) action rows: the direction of components 0-1 at
    ``max_speed`` (a diagonal at the same top speed; none: brake)."""
    direction = (commands[..., :2] - 1).astype(np.float64)
    if np.count_nonzero(direction[..., 0] * direction[..., 1]):  # diagonal: the same top speed
        direction /= np.maximum(1.0, np.hypot(direction[..., 0], direction[..., 1]))[..., None]
    return direction * max_speed
