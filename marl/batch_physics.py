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
    :meth:`drive_to` and :meth:`read_motion` serve all arenas at once. ``compiled=False``
    runs every phase through the Arena API (the reference the tests compare with).
    """

    def __init__(self, n_arenas: int, n_agents: int, compiled: bool | None = None):
        self.n_arenas, self.n_agents = int(n_arenas), int(n_agents)
        self.compiled = chipmunk_helper.available() and (compiled is None or bool(compiled))
        self.arenas: list[Arena | None] = [None] * self.n_arenas
        total = self.n_arenas * self.n_agents
        self._spaces = np.zeros(self.n_arenas, dtype=np.uintp)
        self._controls = np.zeros(total, dtype=np.uintp)
        self._bodies = np.zeros(total, dtype=np.uintp)
        self._motion = np.empty((total, 4))
        self._targets = np.empty((total, 2))
        self._ready: list[bool] | None = None  # inside phases(): which arenas take the compiled path
        self._make_pointers()

    def _make_pointers(self) -> None:
        """The C views of the arrays, made once (``.ctypes`` is slow)."""
        self._space_ptr = _ffi.cast("void *const *", self._spaces.ctypes.data)
        self._control_ptr = _ffi.cast("void *const *", self._controls.ctypes.data)
        self._body_ptr = _ffi.cast("void *const *", self._bodies.ctypes.data)
        self._motion_ptr = _ffi.cast("double *", self._motion.ctypes.data)
        self._target_ptr = _ffi.cast("double *", self._targets.ctypes.data)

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

    @contextmanager
    def phases(self):
        """Run the :meth:`drive_to` calls inside as one block: which arenas can take the compiled path
        is checked (and their spaces locked) once for the block, not once per phase. Only Chipmunk
        runs between the phases, so an arena ready for the first is ready for the rest."""
        if self._ready is not None:  # already inside a block
            yield
            return
        self._ready = Arena.begin_raw_steps(self.arenas) if self.compiled else [False] * self.n_arenas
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

    def read_motion(self) -> np.ndarray:
        """(K*N, 4) every agent's x, y, vx, vy (a view of a buffer the next read overwrites)."""
        if self.compiled:
            _lib.read_motion(self._body_ptr, len(self._bodies), self._motion_ptr)
        else:
            n = self.n_agents
            for k, arena in enumerate(self.arenas):
                self._motion[k * n : (k + 1) * n] = arena.body_states()[0][:, :4]
        return self._motion
