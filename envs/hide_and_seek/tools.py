"""The box verbs of hide-and-seek (grab, lock, unlock), as a mixin of :class:`envs.hide_and_seek.hide_and_seek.HideAndSeekEnv`.

Kept apart from the step pipeline so each rule reads on its own. The rules:

- **grab** (component 3): 1 takes hold of the nearest unlocked box the agent sees within
  ``grab_reach`` and keeps it while 1; 0 lets go. ``grab_joint="pivot"``: a pivot joint at
  the agent's centre, about which the box turns freely; ``"weld"``: a gear joint also holds
  the box's angle, and each turn of the holder turns the box with it.
- **lock, v0** (``lock_rule="toggle"``, component 4 in {0, 1}): a press (1 after 0)
  toggles the nearest box seen within reach: unlocked -> locked for the presser's team;
  locked by its own team -> unlocked; locked by the other team -> left alone.
- **lock, v1** (``lock_rule="hold_to_unlock"``, component 4 in {0, 1, 2}): 0 does
  nothing; 1 locks the nearest *unlocked* box seen within reach (holding 1 never unlocks
  anything); 2 held for ``unlock_steps`` steps in a row on the same box (seen within
  reach every step) unlocks the nearest box the agent's own team locked. A box the other
  team locked is never unlocked.

With ``rigid_locks`` a box overlapping a wall by more than :data:`SETTLED` cannot be
locked (it must first be pushed clear), and a locked box is a kinematic body that
nothing moves. The rules run with the actions, before the step's physics: a lock freezes the
box where it is at the *start* of its step (it does not move in that step at all;
:meth:`marl.arena.Arena.freeze_box`), and an unlock frees it from the start of its step. In every rule a box changes state at most once per step (the
lowest-numbered agent wins) and a box that gets locked is let go by everyone holding it.
"""

from __future__ import annotations

import math

import numpy as np

from envs.hide_and_seek.actions import LOCK, UNLOCK

#: The deepest wall overlap (m) of a box that may still be locked under ``rigid_locks``.
SETTLED = 0.01


class BoxTools:
    """Grab / lock / unlock on the env's arena (see the module docstring)."""

    def _reachable_boxes(self, who: list[bool]) -> list[list[float]]:
        """For the agents in ``who``: per box, the gap from the agent's surface to the box's
        boundary, +inf where the agent does not see the box or it is beyond ``grab_reach``.

        Plain floats: only a few agent-box pairs are ever asked about in one step.
        """
        reach, radius = self.config.grab_reach, self._spec.radius
        boxes = self._box_state.tolist()
        half = self.arena.box_half_extents.tolist()
        sees = self._sees_boxes.tolist()
        out: list[list[float]] = []
        for i, (x, y) in enumerate(self._positions.tolist()):
            row = [math.inf] * len(boxes)
            if who[i]:
                for k, ((bx, by, _, _, angle), (hx, hy)) in enumerate(zip(boxes, half)):
                    if sees[i][k]:
                        c, s = math.cos(angle), math.sin(angle)
                        dx, dy = x - bx, y - by
                        qx = abs(dx * c + dy * s) - hx  # into the box's frame
                        qy = abs(-dx * s + dy * c) - hy
                        gap = math.hypot(max(qx, 0.0), max(qy, 0.0)) - radius
                        if gap <= reach:
                            row[k] = gap
            out.append(row)
        return out

    @staticmethod
    def _nearest(row: list[float], allowed: list[bool] | None = None) -> int | None:
        best, box = math.inf, None
        for k, gap in enumerate(row):
            if gap < best and (allowed is None or allowed[k]):
                best, box = gap, k
        return box

    def _set_lock(self, box: int, team: int) -> None:
        self._lock_team[box] = team
        self._locks[team] += 1
        self.arena.freeze_box(box, rigid=self.config.rigid_locks)
        for j in np.flatnonzero(self._holding == box).tolist():
            self._release(j)

    def _clear_lock(self, box: int) -> None:
        self._unlocks[int(self._lock_team[box])] += 1
        self._lock_team[box] = -1
        self.arena.unfreeze_box(box)

    def _lockable(self, box: int) -> bool:
        return not self.config.rigid_locks or self.arena.box_wall_overlap(box) <= SETTLED

    def _toggle_locks(self, presses: list[bool], near: list[list[float]]) -> None:
        """v0: lock presses (1 after 0) toggle; each box changes state at most once per step."""
        changed = set()
        for i, pressed in enumerate(presses):
            if not pressed or not near[i]:
                continue
            box = self._nearest(near[i])
            if box is None or box in changed:
                continue
            team = int(self._team[i])
            if self._lock_team[box] < 0:
                if self._lockable(box):
                    self._set_lock(box, team)
                    changed.add(box)
            elif self._lock_team[box] == team:
                self._clear_lock(box)
                changed.add(box)

    def _hold_locks(self, lock: list[int], near: list[list[float]] | None) -> None:
        """v1: 1 locks the nearest unlocked box; 2 held ``unlock_steps`` steps unlocks one's own team's box."""
        changed = set()
        for i, value in enumerate(lock):
            target = None
            if value == UNLOCK and near is not None:
                own = (self._lock_team == self._team[i]).tolist()
                target = self._nearest(near[i], own)
            if target is None or target != self._unlock_target[i]:
                self._unlock_progress[i] = 0
            self._unlock_target[i] = target
            if target is not None:
                self._unlock_progress[i] += 1
                if self._unlock_progress[i] >= self.config.unlock_steps and target not in changed:
                    self._clear_lock(target)
                    changed.add(target)
                    self._unlock_progress[i], self._unlock_target[i] = 0, None
            if value == LOCK and near is not None:
                free = (self._lock_team < 0).tolist()
                box = self._nearest(near[i], free)
                if box is not None and box not in changed and self._lockable(box):
                    self._set_lock(box, int(self._team[i]))
                    changed.add(box)

    def _grab(self, grab: list[bool], wants: list[bool], near: list[list[float]] | None) -> None:
        """Grab 1 takes (or keeps) hold of the nearest unlocked box seen within reach; 0 lets go."""
        for i, (g, held) in enumerate(zip(grab, self._holding.tolist())):
            if held >= 0 and not g:
                self._release(i)
        if near is None or True not in wants:
            return
        free = (self._lock_team < 0).tolist()
        for i, want in enumerate(wants):
            if not want or self._holding[i] >= 0:
                continue
            box = self._nearest(near[i], free)
            if box is not None:
                torque = self.config.grab_torque if self.config.grab_joint == "weld" else None
                self._grab_joints[i] = self.arena.join_agent_to_box(i, box, self.config.grab_force, torque)
                self._holding[i] = box
                self._grabs[int(self._team[i])] += 1

    def _turn_held_boxes(self, turns: np.ndarray) -> None:
        """Each agent's turn this step (-1, 0, 1 per agent) turns the box it holds by a weld grab.

        A heading grows counter-clockwise on the page, a Pymunk angle clockwise (y grows
        south), so the box turns by minus the heading's change: it swings round with its holder."""
        if self.config.grab_joint != "weld":
            return
        for i in np.flatnonzero(turns * (self._holding >= 0)).tolist():
            self.arena.turn_held_box(self._grab_joints[i], -float(turns[i]) * self.config.turn_step)

    def _release(self, i: int) -> None:
        self.arena.remove_joints(self._grab_joints[i])
        self._grab_joints[i] = None
        self._holding[i] = -1
