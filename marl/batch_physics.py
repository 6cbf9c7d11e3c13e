"""The position drive, substeps and state reads of many arenas in a few foreign calls.

An env step of a batch of K arenas (:mod:`envs.warehouse.fleet`) parks every agent's
control body at its target, runs each space's substeps and reads every agent's centre and
velocity. Through the :class:`marl.arena.Arena` API that is a few Python calls per arena
and per phase, each crossing into Chipmunk through pymunk's cffi layer; at a few robots an
arena they cost about as much as the substeps themselves. :class:`BatchPhysics` makes the
same Chipmunk calls, in the same order, from one small C loop per phase over all arenas
(:mod:`marl.chipmunk_helper`), so the trajectories are the same to the bit and Python does work
per phase, not per arena.

The loops are :mod:`marl.chipmunk_helper`'s; where it cannot be built (no C compiler),
every phase runs through the Arena API instead, with the same numbers.

An arena takes the compiled path only while nothing in it needs pymunk's Python layer: no
bodies pymunk has still to check or objects it is to add or remove, no post-step callbacks,
no pinned agents and no velocity drive (:meth:`marl.arena.Arena.raw_drive_ready`). Others
(an arena's first step after its reset, for instance) go through ``drive_to`` and ``step``.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from marl import chipmunk_helper
from marl.arena import Arena
from marl.chipmunk_helper import ffi as _ffi
from marl.chipmunk_helper import handle as _handle
from marl.chipmunk_helper import helper as _lib


class BatchPhysics:
    """The physics of K arenas of N agents each, agent ``k * N + i`` being agent i of arena k.

    :meth:`bind` hands it arena k (after every reset, which builds a new arena); then
    :meth:`drive_to` (the position drive), :meth:`drive_with_velocity` (the velocity drive,
    pinned agents held), :meth:`read_motion` and :meth:`read_states` (agents, then ``n_boxes``
    boxes an arena) serve all arenas at once. ``compiled=False`` runs every phase through the
    Arena API (the reference the tests compare with).
    """

    def __init__(self, n_arenas: int, n_agents: int, compiled: bool | None = None, n_boxes: int = 0):
        self.n_arenas, self.n_agents, self.n_boxes = int(n_arenas), int(n_agents), int(n_boxes)
        self.compiled = chipmunk_helper.available() and (compiled is None or bool(compiled))
        self.arenas: list[Arena | None] = [None] * self.n_arenas
        total = self.n_arenas * self.n_agents
        self._spaces = np.zeros(self.n_arenas, dtype=np.uintp)
        self._controls = np.zeros(total, dtype=np.uintp)
        self._bodies = np.zeros(total, dtype=np.uintp)
        self._targets = np.empty((total, 2))
        per_arena = self.n_agents + self.n_boxes
        self._state_bodies = np.zeros(self.n_arenas * per_arena, dtype=np.uintp)  # each arena's agents, then its boxes
        self._states = np.empty((self.n_arenas * per_arena, 5))
        self._hold = np.zeros(total, dtype=np.uint8)  # pinned agents (Arena.pin_agents) ...
        self._held = np.zeros((total, 2))  # ... and where they are held
        self._pin_versions = [None] * self.n_arenas
        self._ready: list[bool] | None = None  # inside phases(): which arenas take the compiled path
        self._make_pointers()

    def _make_pointers(self) -> None:
        """The C views of the arrays, made once (``.ctypes`` is slow)."""
        self._space_ptr = _ffi.cast("void *const *", self._spaces.ctypes.data)
        self._control_ptr = _ffi.cast("void *const *", self._controls.ctypes.data)
        self._body_ptr = _ffi.cast("void *const *", self._bodies.ctypes.data)
        self._target_ptr = _ffi.cast("double *", self._targets.ctypes.data)
        self._state_body_ptr = _ffi.cast("void *const *", self._state_bodies.ctypes.data)
        self._state_ptr = _ffi.cast("double *", self._states.ctypes.data)
        self._hold_ptr = _ffi.cast("unsigned char *", self._hold.ctypes.data)
        self._held_ptr = _ffi.cast("double *", self._held.ctypes.data)

    def __getstate__(self) -> dict:
        # Pointers do not pickle (SuperSuit and multiprocessing copy envs): made anew on unpickling.
        return {name: value for name, value in self.__dict__.items() if not name.endswith("_ptr")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._make_pointers()
        for k, arena in enumerate(self.arenas):
            if arena is not None:
                self.bind(k, arena)  # the copies' Chipmunk objects live at new addresses

    def bind(self, k: int, arena: Arena) -> None:
        """Arena k is now ``arena`` (with ``n_agents`` agents)."""
        if len(arena.bodies) != self.n_agents:
            raise ValueError(f"arena: must have {self.n_agents} agents, got {len(arena.bodies)}")
        self.arenas[k] = arena
        rows = slice(k * self.n_agents, (k + 1) * self.n_agents)
        self._spaces[k] = _handle(arena.space._space)
        self._controls[rows] = [_handle(c._body) for c in arena.controls]
        self._bodies[rows] = [_handle(b._body) for b in arena.bodies]
        if len(arena.box_bodies) != self.n_boxes:
            raise ValueError(f"arena: must have {self.n_boxes} boxes, got {len(arena.box_bodies)}")
        per_arena = self.n_agents + self.n_boxes
        self._state_bodies[k * per_arena : (k + 1) * per_arena] = [_handle(b._body) for b in arena.bodies + arena.box_bodies]
        self._pin_versions[k] = None  # read its pins afresh

    @contextmanager
    def phases(self, velocity: bool = False):
        """Run the :meth:`drive_to` (or, ``velocity``, :meth:`drive_with_velocity`) calls inside as one
        block: which arenas can take the compiled path is checked (and their spaces locked) once for
        the block, not once per phase. Only Chipmunk runs between the phases, so an arena ready for
        the first is ready for the rest."""
        if self._ready is not None:  # already inside a block
            yield
            return
        self._ready = Arena.begin_raw_steps(self.arenas, velocity) if self.compiled else [False] * self.n_arenas
        try:
            yield
        finally:
            ready, self._ready = self._ready, None
            Arena.end_raw_steps(self.arenas, ready)

    def drive_to(self, targets: np.ndarray, substeps: int) -> None:
        """Park every agent's control body at its row of ``targets`` (K*N, 2) and run ``substeps``
        substeps of every arena (:meth:`marl.arena.Arena.drive_to`, then ``step``)."""
        with self.phases():
            self._drive_to(targets, int(substeps), self._ready)

    def _drive_to(self, targets: np.ndarray, substeps: int, ready: list[bool]) -> None:
        n = self.n_agents
        if all(ready):
            self._targets[:] = targets
            _lib.set_positions(self._control_ptr, self._target_ptr, len(self._targets))
            _lib.step_spaces(self._space_ptr, self.n_arenas, substeps, self.arenas[0].dt)
            return
        for k, (arena, raw) in enumerate(zip(self.arenas, ready)):
            rows = slice(k * n, (k + 1) * n)
            if raw:
                self._targets[rows] = targets[rows]
                _lib.set_positions(self._control_ptr + k * n, self._target_ptr + 2 * k * n, n)
                _lib.step_spaces(self._space_ptr + k, 1, substeps, arena.dt)
            else:
                arena.drive_to(targets[rows])
                arena.step(substeps)

    def drive_with_velocity(self, velocities: np.ndarray, substeps: int) -> None:
        """Every agent's control body from its agent's position at its row of ``velocities`` (K*N, 2),
        pinned agents held, then ``substeps`` substeps of every arena
        (:meth:`marl.arena.Arena.drive_with_velocity` with ``catch_up=True``, then ``step``)."""
        with self.phases(velocity=True):
            ready, n, substeps = self._ready, self.n_agents, int(substeps)
            if not all(ready):
                for k, (arena, raw) in enumerate(zip(self.arenas, ready)):
                    if not raw:
                        arena.drive_with_velocity(velocities[k * n : (k + 1) * n])
                        arena.step(substeps)
            if not any(ready):
                return
            self._refresh_pins()
            self._targets[:] = velocities  # (the velocities, in the targets' buffer)
            lib = _lib
            if all(ready):
                lib.drive_velocities(self._body_ptr, self._control_ptr, self._target_ptr, self._hold_ptr, self._held_ptr, len(self._targets))
                lib.step_spaces(self._space_ptr, self.n_arenas, substeps, self.arenas[0].dt)
            else:
                for k, (arena, raw) in enumerate(zip(self.arenas, ready)):
                    if raw:
                        at = k * n
                        lib.drive_velocities(self._body_ptr + at, self._control_ptr + at, self._target_ptr + 2 * at,
                                             self._hold_ptr + at, self._held_ptr + 2 * at, n)  # fmt: skip
                        lib.step_spaces(self._space_ptr + k, 1, substeps, arena.dt)
            Arena.mark_velocity_driven(self.arenas, ready)

    def _refresh_pins(self) -> None:
        """Copy the pins of every arena whose pins changed since the last look (Arena.pins_version)."""
        versions = [arena.pins_version for arena in self.arenas]
        if versions == self._pin_versions:
            return
        n = self.n_agents
        for k, (arena, version) in enumerate(zip(self.arenas, versions)):
            if version != self._pin_versions[k]:
                self._hold[k * n : (k + 1) * n] = 0
                for i, xy in arena.pin_table():
                    self._hold[k * n + i] = 1
                    self._held[k * n + i] = xy
        self._pin_versions = versions

    def read_states(self) -> np.ndarray:
        """(K, N + B, 5) every arena's agents then boxes, ``x, y, vx, vy, angle`` (:meth:`marl.arena.Arena.body_states`'s
        rows; a view of a buffer the next read overwrites)."""
        per_arena = self.n_agents + self.n_boxes
        states = self._states.reshape(self.n_arenas, per_arena, 5)
        if self.compiled:
            _lib.read_states(self._state_body_ptr, len(self._state_bodies), self._state_ptr)
        else:
            for k, arena in enumerate(self.arenas):
                agents, boxes = arena.body_states()
                states[k, : self.n_agents], states[k, self.n_agents :] = agents, boxes
        return states

    def read_arena(self, k: int) -> np.ndarray:
        """(N + B, 5) arena k's rows of :meth:`read_states` alone (a bound arena; the others may be
        unbound yet, as while a vector env resets its arenas one by one)."""
        per_arena = self.n_agents + self.n_boxes
        states = self._states.reshape(self.n_arenas, per_arena, 5)[k]
        if self.compiled:
            _lib.read_states(self._state_body_ptr + k * per_arena, per_arena, self._state_ptr + 5 * k * per_arena)
        else:
            agents, boxes = self.arenas[k].body_states()
            states[: self.n_agents], states[self.n_agents :] = agents, boxes
        return states

    def read_motion(self) -> np.ndarray:
        """(K*N, 4) every agent's x, y, vx, vy (of :meth:`read_states`, whose buffer the next read overwrites)."""
        return self.read_states()[:, : self.n_agents, :4].reshape(-1, 4)
