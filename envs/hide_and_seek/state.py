"""The public state of a hide-and-seek episode, read-only, as a mixin of :class:`envs.hide_and_seek.hide_and_seek.HideAndSeekEnv`
(its rows of :class:`envs.hide_and_seek.arenas.HideAndSeekArenas`).

Scripted players (:mod:`policies.hide_and_seek.scripted`), drawing and analysis tools read these
properties, never the env's private fields; each is a copy, and each raises a clear
RuntimeError before the first ``reset()`` (or after ``close()``).
"""

from __future__ import annotations

import numpy as np

#: Team names by team index (0 hiders, 1 seekers).
TEAMS = ("hider", "seeker")


class PublicState:
    """The read-only state properties (see the module docstring)."""

    @property
    def agent_positions(self) -> np.ndarray:
        """(N, 2) agent centres in metres, a copy."""
        self._require_reset("agent_positions")
        return self._batch.agent_state[self._slot, :, :2].copy()

    @property
    def agent_headings(self) -> np.ndarray:
        """(N,) headings in radians (from east towards north on the page), a copy."""
        self._require_reset("agent_headings")
        return self._batch.headings[self._slot].copy()

    @property
    def box_positions(self) -> np.ndarray:
        """(B, 2) box centres in metres, a copy."""
        self._require_reset("box_positions")
        return self._batch.box_state[self._slot, :, :2].copy()

    @property
    def box_angles(self) -> np.ndarray:
        """(B,) box angles in radians (Pymunk body angles), a copy."""
        self._require_reset("box_angles")
        return self._batch.box_state[self._slot, :, 4].copy()

    @property
    def box_half_extents(self) -> np.ndarray:
        """(B, 2) half width and half height of every box, a copy."""
        self._require_reset("box_half_extents")
        return self.arena.box_half_extents.copy()

    @property
    def is_hider(self) -> np.ndarray:
        """(N,) bool in agent order: True for hiders, a copy."""
        return self._batch.is_hider.copy()

    @property
    def step_count(self) -> int:
        """Env steps taken this episode."""
        self._require_reset("step_count")
        return self._step_count

    @property
    def prep_steps(self) -> int:
        """Steps of the preparation phase (seekers frozen)."""
        return self._batch.prep_steps

    @property
    def box_locks(self) -> list[str | None]:
        """Per box: the team that locked it (``"hider"`` / ``"seeker"``) or None."""
        self._require_reset("box_locks")
        return [TEAMS[t] if t >= 0 else None for t in self._batch.lock_team[self._slot].tolist()]

    @property
    def holding(self) -> dict[str, int]:
        """Per agent: the index of the box it holds, -1 for none."""
        self._require_reset("holding")
        return dict(zip(self.possible_agents, self._batch.holding[self._slot].tolist()))

    @property
    def sees_agents(self) -> np.ndarray:
        """(N, N) bool: ``[i, j]`` is True when agent i sees agent j now, a copy."""
        self._require_reset("sees_agents")
        return self._batch.sees_agents[self._batch.rows(self._slot)].copy()

    @property
    def sees_boxes(self) -> np.ndarray:
        """(N, B) bool: ``[i, b]`` is True when agent i sees box b now, a copy."""
        self._require_reset("sees_boxes")
        return self._batch.sees_boxes[self._batch.rows(self._slot)].copy()

    @property
    def rays(self) -> np.ndarray:
        """(N, n_rays) range-finder distances in metres (ray k at the heading + 2 pi k / n_rays), a copy."""
        self._require_reset("rays")
        return self._batch.rays[self._batch.rows(self._slot)].copy()

    @property
    def in_preparation(self) -> bool:
        """True while the next step is in the preparation phase."""
        self._require_reset("in_preparation")
        return self._step_count < self._batch.prep_steps
