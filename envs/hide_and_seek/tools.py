"""The box verbs of hide-and-seek (grab, lock, unlock) for K arenas at once, as a mixin of
:class:`envs.hide_and_seek.arenas.HideAndSeekArenas`.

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
:meth:`marl.arena.Arena.freeze_box`), and an unlock frees it from the start of its step. In every
rule a box changes state at most once per step (the lowest-numbered agent wins) and a box that
gets locked is let go by everyone holding it.

**Batched.** The tests of every rule are numpy over all arenas and agents at once: which boxes
each agent sees within reach (:meth:`BoxTools.box_gaps`), the nearest box under each rule's mask
(:func:`nearest`), who lets go, who grabs what, whose unlock counter runs on or starts again. Within an arena the rules are sequential (agent i's lock or unlock changes what agent
i + 1 may lock or unlock), so an arena where some agent could change a box's state at the
step's start is played agent by agent, each agent's turn still numpy over those arenas; in
every other arena nothing changes state and the counters move in one go. Only the Pymunk work
is per body: the joints made and removed, a box frozen or freed, a lock's wall-overlap query.
"""

from __future__ import annotations

import math

import numpy as np

from envs.hide_and_seek.actions import LOCK, UNLOCK

#: The deepest wall overlap (m) of a box that may still be locked under ``rigid_locks``.
SETTLED = 0.01

#: Margin (m) of the reach pre-check: far above rounding, so no box within reach is ever missed.
REACH_MARGIN = 1e-6


def nearest(gaps: np.ndarray, allowed: np.ndarray | None = None) -> np.ndarray:
    """Per row of ``gaps`` (..., B): the index of the smallest finite gap among the ``allowed`` boxes
    (the lowest index of equal ones), -1 where there is none."""
    masked = gaps if allowed is None else np.where(allowed, gaps, np.inf)
    return np.where(masked.min(axis=-1) < np.inf, masked.argmin(axis=-1), -1)


class BoxTools:
    """Grab / lock / unlock on every arena (see the module docstring)."""

    # --- the tests, numpy over all arenas -----------------------------------------------

    def box_gaps(self) -> np.ndarray | None:
        """(K, N, B): the gap from each agent's surface to each box's boundary where the agent sees
        the box within ``grab_reach``, +inf elsewhere; None when no agent of any arena sees a box
        within reach (then no rule can take or change a box).

        A numpy pre-check over all arenas keeps the pairs whose centres are close enough for the
        box to be within reach at all (and which the agent sees); their gaps, a handful a step, are
        computed in Python floats, as the rules always computed them (numpy's cos, sin and hypot
        may differ from ``math``'s in the last bit, and a rule must decide as it did)."""
        K, N, B = self.n_arenas, self.n_agents, self.n_boxes
        gap = self.agent_state[:, :, None, :2] - self.box_state[:, None, :, :2]
        close = (gap * gap).sum(axis=3) <= self._reach_bound * self._reach_bound
        candidates = np.nonzero(close & self.sees_boxes.reshape(K, N, B))
        gaps = None
        for k, i, b in zip(*(axis.tolist() for axis in candidates)):
            value = self._gap(k, i, b)
            if value is not None:
                if gaps is None:
                    gaps = np.full((K, N, B), np.inf)
                gaps[k, i, b] = value
        return gaps

    def _gap(self, k: int, i: int, b: int) -> float | None:
        """Agent i of arena k's gap to box b in Python floats; None beyond ``grab_reach``."""
        radius = self.spec.radius
        x, y = self.agent_state[k, i, :2].tolist()
        bx, by, _, _, angle = self.box_state[k, b].tolist()
        hx, hy = self.half_extents[k * self.n_boxes + b].tolist()
        c, s = math.cos(angle), math.sin(angle)
        dx, dy = x - bx, y - by
        qx = abs(dx * c + dy * s) - hx  # into the box's frame
        qy = abs(-dx * s + dy * c) - hy
        gap = math.hypot(max(qx, 0.0), max(qy, 0.0)) - radius
        return gap if gap <= self.config.grab_reach else None

    # --- one step's rules ---------------------------------------------------------------

    def use_tools(self, commands: np.ndarray) -> None:
        """The lock rule, then the grab rule, of every arena (``commands`` (K, N, 5))."""
        grab, values = commands[..., 3] == 1, commands[..., 4]
        lock = values == LOCK
        wants = grab & (self.holding < 0)
        gaps = self.box_gaps() if self.n_boxes else None
        if self.config.lock_rule == "toggle":
            if gaps is not None:
                self._toggle_locks(lock & ~self.lock_pressed, gaps)
        elif gaps is not None:
            self._hold_locks(values, gaps)
        elif self.unlock_progress.any():  # no box within reach anywhere: every unlock starts again
            self.unlock_progress[:], self.unlock_target[:] = 0, -1
        self.lock_pressed[:] = lock
        if self.holding.max() >= 0:
            for k, i in zip(*np.nonzero((self.holding >= 0) & ~grab)):
                self._release(int(k), int(i))
        if gaps is not None and wants.any():
            boxes = nearest(gaps, (self.lock_team < 0)[:, None, :])
            boxes[~wants] = -1
            cfg = self.config
            torque = cfg.grab_torque if cfg.grab_joint == "weld" else None
            for k, i in zip(*np.nonzero(boxes >= 0)):
                k, i, box = int(k), int(i), int(boxes[k, i])
                self.grab_joints[k][i] = self.arenas[k].join_agent_to_box(i, box, cfg.grab_force, torque)
                self.holding[k, i] = box
                self.grabs[k, self.team[i]] += 1

    def _toggle_locks(self, presses: np.ndarray, gaps: np.ndarray) -> None:
        """v0: lock presses (1 after 0) toggle the nearest box; each box changes state at most once per step."""
        boxes = nearest(gaps)
        boxes[~presses] = -1
        K = self.n_arenas
        team = self.team[None, :]
        state = np.take_along_axis(self.lock_team, np.maximum(boxes, 0), axis=1)
        may = (boxes >= 0) & ((state < 0) | (state == team))  # at the step's start
        busy = np.flatnonzero(may.any(axis=1))
        if not len(busy):
            return
        changed = np.zeros((K, self.n_boxes), dtype=bool)
        for i in range(self.n_agents):
            box = boxes[busy, i]
            act = busy[(box >= 0) & ~changed[busy, np.maximum(box, 0)]]
            if not len(act):
                continue
            box = boxes[act, i]
            state = self.lock_team[act, box]
            t = int(self.team[i])
            for k, b, s in zip(act.tolist(), box.tolist(), state.tolist()):
                if s < 0 and self._lockable(k, b):
                    self._set_lock(k, b, t)
                    changed[k, b] = True
                elif s == t:
                    self._clear_lock(k, b)
                    changed[k, b] = True

    def _hold_locks(self, values: np.ndarray, gaps: np.ndarray) -> None:
        """v1: 1 locks the nearest unlocked box; 2 held ``unlock_steps`` steps unlocks one's own team's box."""
        progress, target = self.unlock_progress, self.unlock_target
        steps = self.config.unlock_steps
        team = self.team[None, :]
        lock_team = self.lock_team[:, None, :]  # (K, 1, B) at the step's start
        # Every agent's turn as if nothing changed state before it in its arena.
        aims = nearest(gaps, lock_team == team[..., None])
        aims[values != UNLOCK] = -1
        runs = (aims >= 0) & (aims == target)
        counts = np.where(runs, progress, 0) + (aims >= 0)
        locks = nearest(gaps, lock_team < 0)
        locks[values != LOCK] = -1
        # Where no agent's turn changes a box's state, that is what happens.
        busy = ((counts >= steps) | (locks >= 0)).any(axis=1)
        calm = ~busy
        progress[calm], target[calm] = counts[calm], aims[calm]
        busy = np.flatnonzero(busy)
        if len(busy):
            self._hold_locks_in_turn(busy, values[busy], gaps[busy])

    def _hold_locks_in_turn(self, arenas: np.ndarray, values: np.ndarray, gaps: np.ndarray) -> None:
        """:meth:`_hold_locks` in ``arenas``, agent by agent (numpy over those arenas): each turn sees
        the locks and unlocks of the agents before it."""
        progress, target = self.unlock_progress, self.unlock_target
        steps = self.config.unlock_steps
        changed = np.zeros((len(arenas), self.n_boxes), dtype=bool)
        rows = np.arange(len(arenas))
        for i in range(self.n_agents):
            t = int(self.team[i])
            lock_team = self.lock_team[arenas]
            aim = nearest(gaps[:, i], lock_team == t)
            aim[values[:, i] != UNLOCK] = -1
            has = aim >= 0
            count = np.where(has & (aim == target[arenas, i]), progress[arenas, i], 0) + has
            target[arenas, i] = aim
            progress[arenas, i] = count
            for j in np.flatnonzero(has & (count >= steps) & ~changed[rows, np.maximum(aim, 0)]).tolist():
                k, b = int(arenas[j]), int(aim[j])
                self._clear_lock(k, b)
                changed[j, b] = True
                progress[k, i], target[k, i] = 0, -1
            if not (values[:, i] == LOCK).any():
                continue
            box = nearest(gaps[:, i], self.lock_team[arenas] < 0)  # after this agent's unlock
            box[values[:, i] != LOCK] = -1
            for j in np.flatnonzero((box >= 0) & ~changed[rows, np.maximum(box, 0)]).tolist():
                k, b = int(arenas[j]), int(box[j])
                if self._lockable(k, b):
                    self._set_lock(k, b, t)
                    changed[j, b] = True

    # --- the Pymunk work, per body -------------------------------------------------------

    def _lockable(self, k: int, box: int) -> bool:
        return not self.config.rigid_locks or self.arenas[k].box_wall_overlap(box) <= SETTLED

    def _set_lock(self, k: int, box: int, team: int) -> None:
        self.lock_team[k, box] = team
        self.locks[k, team] += 1
        self.arenas[k].freeze_box(box, rigid=self.config.rigid_locks)
        for j in np.flatnonzero(self.holding[k] == box).tolist():
            self._release(k, j)

    def _clear_lock(self, k: int, box: int) -> None:
        self.unlocks[k, self.lock_team[k, box]] += 1
        self.lock_team[k, box] = -1
        self.arenas[k].unfreeze_box(box)

    def turn_held_boxes(self, turns: np.ndarray) -> None:
        """Each agent's turn this step (-1, 0, 1; (K, N)) turns the box it holds by a weld grab.

        A heading grows counter-clockwise on the page, a Pymunk angle clockwise (y grows
        south), so the box turns by minus the heading's change: it swings round with its holder."""
        if self.config.grab_joint != "weld":
            return
        step = self.config.turn_step
        for k, i in zip(*np.nonzero(turns * (self.holding >= 0))):
            self.arenas[k].turn_held_box(self.grab_joints[k][i], -float(turns[k, i]) * step)

    def _release(self, k: int, i: int) -> None:
        self.arenas[k].remove_joints(self.grab_joints[k][i])
        self.grab_joints[k][i] = None
        self.holding[k, i] = -1
