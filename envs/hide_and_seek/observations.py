"""The observation vector of hide-and-seek: its named layout, its bounds, and the batch that fills it.

The field table is in the env's module docstring (:mod:`envs.hide_and_seek.hide_and_seek`);
:func:`observation_layout` gives the same fields by name (:class:`envs.base.ObservationLayout`),
and :class:`Observer` fills every agent's vector from the env's state, for one arena or K at
once: through the compiled kernel :data:`envs.hide_and_seek.kernels.observations`
(:meth:`Observer.fill`), or as a numpy batch (:meth:`Observer.observe_arenas`, its twin and
the path without numba); the two agree to the bit.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from envs.base import ObservationLayout
from envs.hide_and_seek import kernels

#: Own fields, each with its (low, high) bounds, in order.
SELF_FIELDS = (
    ("team", 1, 0, 1),
    ("preparation", 1, 0, 1),
    ("time", 1, 0, 1),
    ("position", 2, -0.5, 1.5),
    ("velocity", 2, -2, 2),
    ("heading", 2, -1, 1),
    ("holding", 1, 0, 1),
    ("lock_pressed", 1, 0, 1),
)
#: One slot per other agent: its columns and their bounds.
AGENT_COLUMNS = ("team", "visible", "rel_x", "rel_y", "rel_vx", "rel_vy")
AGENT_BOUNDS = ([0, 0, -1, -1, -2, -2], [1, 1, 1, 1, 2, 2])
#: One slot per box (square boxes: orientation as cos 4b, sin 4b; planks: cos 2b, sin 2b).
BOX_COLUMNS = ("visible", "rel_x", "rel_y", "rel_vx", "rel_vy", "cos_4b", "sin_4b", "locked_own", "locked_other")
PLANK_COLUMNS = ("visible", "rel_x", "rel_y", "rel_vx", "rel_vy", "cos_2b", "sin_2b", "locked_own", "locked_other")
BOX_BOUNDS = ([0, -1, -1, -2, -2, -1, -1, 0, 0], [1, 1, 1, 2, 2, 1, 1, 1, 1])


def observation_layout(n_agents: int, n_boxes: int, n_rays: int, symmetry: int = 4) -> ObservationLayout:
    """The named fields of an agent's observation (``symmetry``: 4 for square boxes, 2 for planks)."""
    return ObservationLayout.of(
        *((name, size) for name, size, _, _ in SELF_FIELDS),
        ("agents", n_agents - 1, AGENT_COLUMNS),
        ("boxes", n_boxes, BOX_COLUMNS if symmetry == 4 else PLANK_COLUMNS),
        ("rays", n_rays),
    )


def observation_space(n_agents: int, n_boxes: int, n_rays: int) -> spaces.Box:
    """The ``Box`` of the layout, field by field bounded as documented."""
    own_low = [low for _, size, low, _ in SELF_FIELDS for _ in range(size)]
    own_high = [high for _, size, _, high in SELF_FIELDS for _ in range(size)]
    low = np.concatenate(
        [own_low, np.tile(AGENT_BOUNDS[0], n_agents - 1), np.tile(BOX_BOUNDS[0], n_boxes), np.zeros(n_rays)]
    ).astype(np.float32)
    high = np.concatenate(
        [own_high, np.tile(AGENT_BOUNDS[1], n_agents - 1), np.tile(BOX_BOUNDS[1], n_boxes), np.ones(n_rays)]
    ).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


class Observer:
    """Fills the observations of every agent at once.

    Built once per env: what never changes (team flags, the other-agent index of every
    slot, the scales and the bounds) is computed here, so :meth:`observe` is a couple of
    dozen numpy operations for all agents.
    """

    def __init__(self, is_hider: np.ndarray, n_boxes: int, n_rays: int, span: float, scale_xy: np.ndarray,
                 max_speed: float, ray_range: float, max_cycles: int, symmetry: int = 4):  # fmt: skip
        n = len(is_hider)
        self.n, self.n_boxes, self.n_rays = n, n_boxes, n_rays
        self.symmetry = float(symmetry)
        self.layout = observation_layout(n, n_boxes, n_rays, symmetry)
        self.space = observation_space(n, n_boxes, n_rays)
        self._low = self.space.low.astype(np.float64)
        self._high = self.space.high.astype(np.float64)
        self._team = np.where(is_hider, 0, 1)
        self._others = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.int64).reshape(n, n - 1)
        self._rows = np.arange(n)[:, None]
        self._scale_xy, self._ray_scale, self._max_cycles = scale_xy, 1.0 / ray_range, max_cycles
        self._state_scale = np.array([1.0 / span] * 2 + [1.0 / max_speed] * 2)
        self._agents_at = self.layout.start("agents")
        self._boxes_at = self.layout.start("boxes")
        self._rays_at = self.layout.start("rays")
        self._is_hider = np.asarray(is_hider, dtype=bool)
        self._template = np.zeros((n, self.layout.size))
        self._template[:, self.layout.start("team")] = is_hider
        if n > 1:
            self._template[:, self._agents_at : self._boxes_at : len(AGENT_COLUMNS)] = is_hider[self._others]

    def fill(self, out: np.ndarray, step_counts: np.ndarray, prep_steps: int, agent_state: np.ndarray, headings: np.ndarray,
             holding: np.ndarray, lock_pressed: np.ndarray, sees_agents: np.ndarray, sees_boxes: np.ndarray,
             box_state: np.ndarray, lock_team: np.ndarray, rays: np.ndarray) -> np.ndarray:  # fmt: skip
        """:meth:`observe_arenas` through the compiled kernel, written into ``out`` (K*N, size) float32:
        the per-agent arrays flat over the arenas (``agent_state`` (K*N, 5), ``headings`` (K*N,), ...,
        ``box_state`` (K*B, 5), ``lock_team`` (K*B,)); the same numbers as the twin."""
        kernels.observations(
            step_counts, prep_steps, self._max_cycles, agent_state, headings, holding, lock_pressed, sees_agents,
            sees_boxes, box_state, lock_team, rays, self._is_hider, float(self._scale_xy[0]), float(self._scale_xy[1]),
            float(self._state_scale[0]), float(self._state_scale[2]), self._ray_scale, self.symmetry,
            self._agents_at, self._boxes_at, self._rays_at, self._low, self._high, out,
        )  # fmt: skip
        return out

    def observe(self, step_count: int, prep_steps: int, agent_state: np.ndarray, headings: np.ndarray,
                holding: np.ndarray, lock_pressed: list[bool], sees_agents: np.ndarray, sees_boxes: np.ndarray,
                box_state: np.ndarray, lock_team: np.ndarray, rays: np.ndarray) -> np.ndarray:  # fmt: skip
        """(N, size) float32 observations; ``agent_state`` / ``box_state`` rows are x, y, vx, vy, angle."""
        return self.observe_arenas(
            np.array([step_count]), prep_steps, agent_state[None], headings[None], holding[None],
            np.asarray(lock_pressed, dtype=bool)[None], sees_agents[None], sees_boxes[None], box_state[None],
            lock_team[None], rays[None],
        )[0]  # fmt: skip

    def observe_arenas(self, step_counts: np.ndarray, prep_steps: int, agent_state: np.ndarray, headings: np.ndarray,
                       holding: np.ndarray, lock_pressed: np.ndarray, sees_agents: np.ndarray, sees_boxes: np.ndarray,
                       box_state: np.ndarray, lock_team: np.ndarray, rays: np.ndarray) -> np.ndarray:  # fmt: skip
        """(K, N, size) float32 observations of K arenas at once: every argument of :meth:`observe`
        with a leading arena axis (``step_counts`` (K,)). Every number is computed element by
        element as for one arena, so an arena's rows are :meth:`observe`'s to the bit."""
        n, nb = self.n, self.n_boxes
        k = len(step_counts)
        state = agent_state[..., :4]  # (k, n, 4): x, y, vx, vy
        obs = np.repeat(self._template[None], k, axis=0)
        obs[..., 1] = (step_counts < prep_steps)[:, None]
        obs[..., 2] = (step_counts / self._max_cycles)[:, None]
        obs[..., 3:5] = agent_state[..., :2] / self._scale_xy
        obs[..., 5:7] = agent_state[..., 2:4] * self._state_scale[2]
        obs[..., 7] = np.cos(headings)
        obs[..., 8] = np.sin(headings)
        obs[..., 9] = holding >= 0
        obs[..., 10] = lock_pressed
        if n > 1:
            seen = sees_agents[:, self._rows, self._others]  # (k, n, n-1)
            slots = obs[..., self._agents_at : self._boxes_at].reshape(k, n, n - 1, len(AGENT_COLUMNS))
            slots[..., 1] = seen
            slots[..., 2:] = (state[:, self._others] - state[:, :, None]) * self._state_scale * seen[..., None]
        if nb:
            seen = sees_boxes[..., None]  # (k, n, nb, 1)
            slots = obs[..., self._boxes_at : self._rays_at].reshape(k, n, nb, len(BOX_COLUMNS))
            slots[..., 0:1] = seen
            slots[..., 1:5] = (box_state[:, None, :, :4] - state[:, :, None]) * self._state_scale * seen
            turn = self.symmetry * box_state[..., 4]  # (k, nb)
            locked = lock_team >= 0
            own = lock_team[:, None, :] == self._team[None, :, None]
            slots[..., 5] = np.cos(turn)[:, None, :]
            slots[..., 6] = np.sin(turn)[:, None, :]
            slots[..., 7] = own
            slots[..., 8] = locked[:, None, :] & ~own
            slots[..., 5:] *= seen
        if self.n_rays:
            obs[..., self._rays_at :] = rays * self._ray_scale
        # One clip to the space's bounds does every field's clipping at once.
        return np.clip(obs, self._low, self._high).astype(np.float32)


#: The state vector's fields per agent and per box (see :func:`state_space`).
STATE_AGENT_COLUMNS = ("team", "x", "y", "vx", "vy", "cos_heading", "sin_heading", "holding")
STATE_BOX_COLUMNS = ("x", "y", "vx", "vy", "cos_sym", "sin_sym", "locked_hider", "locked_seeker")


def state_layout(n_agents: int, n_boxes: int) -> ObservationLayout:
    """The named fields of :meth:`HideAndSeekEnv.state`: phase and time, then every agent and every box, unmasked."""
    return ObservationLayout.of(
        ("preparation", 1), ("time", 1), ("agents", n_agents, STATE_AGENT_COLUMNS), ("boxes", n_boxes, STATE_BOX_COLUMNS)
    )


def state_space(n_agents: int, n_boxes: int) -> spaces.Box:
    """Bounds as the observation's: positions / plan size in [-0.5, 1.5], velocities / max_speed in [-2, 2]."""
    agent_low, agent_high = [0, -0.5, -0.5, -2, -2, -1, -1, 0], [1, 1.5, 1.5, 2, 2, 1, 1, 1]
    box_low, box_high = [-0.5, -0.5, -2, -2, -1, -1, 0, 0], [1.5, 1.5, 2, 2, 1, 1, 1, 1]
    low = np.concatenate([[0, 0], np.tile(agent_low, n_agents), np.tile(box_low, n_boxes)]).astype(np.float32)
    high = np.concatenate([[1, 1], np.tile(agent_high, n_agents), np.tile(box_high, n_boxes)]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def global_state(space: spaces.Box, in_preparation: bool, time: float, is_hider: np.ndarray, agent_state: np.ndarray,
                 headings: np.ndarray, holding: np.ndarray, box_state: np.ndarray, lock_team: np.ndarray,
                 scale_xy: np.ndarray, max_speed: float, symmetry: float) -> np.ndarray:  # fmt: skip
    """The full state (float32, ``space``'s shape): nothing masked by sight, for a centralised critic."""
    return global_states(
        space, np.array([in_preparation]), np.array([time]), is_hider, agent_state[None], headings[None], holding[None],
        box_state[None], lock_team[None], scale_xy, max_speed, symmetry,
    )[0]  # fmt: skip


def global_states(space: spaces.Box, in_preparation: np.ndarray, time: np.ndarray, is_hider: np.ndarray,
                  agent_state: np.ndarray, headings: np.ndarray, holding: np.ndarray, box_state: np.ndarray,
                  lock_team: np.ndarray, scale_xy: np.ndarray, max_speed: float, symmetry: float) -> np.ndarray:  # fmt: skip
    """(K, state size) float32: :func:`global_state` of K arenas at once (a leading arena axis on every
    per-arena argument), element by element the same numbers."""
    k, n = agent_state.shape[:2]
    nb = box_state.shape[1]
    agents = np.concatenate([
        np.broadcast_to(is_hider[None, :, None], (k, n, 1)), agent_state[..., :2] / scale_xy, agent_state[..., 2:4] / max_speed,
        np.cos(headings)[..., None], np.sin(headings)[..., None], (holding >= 0)[..., None],
    ], axis=2)  # fmt: skip
    turn = symmetry * box_state[..., 4]
    boxes = np.concatenate([
        box_state[..., :2] / scale_xy, box_state[..., 2:4] / max_speed, np.cos(turn)[..., None], np.sin(turn)[..., None],
        (lock_team == 0)[..., None], (lock_team == 1)[..., None],
    ], axis=2).reshape(k, nb, 8)  # fmt: skip
    flat = np.concatenate([in_preparation.astype(np.float64)[:, None], np.asarray(time, dtype=np.float64)[:, None],
                           agents.reshape(k, -1), boxes.reshape(k, -1)], axis=1)  # fmt: skip
    return np.clip(flat, space.low, space.high).astype(np.float32)
