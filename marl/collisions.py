"""The collisions an arena's agents begin, counted in C where it can be and in Python where it must.

:class:`CollisionCounter` keeps, for one Pymunk space, how many collisions each agent has
begun (agent-wall and agent-agent; one agent-agent collision counts once for each agent)
and, with ``record_contacts``, the contact point of each (renderers draw them).

A Python begin callback costs several microseconds a collision, through pymunk's Arbiter and
Shape wrappers. Without ``record_contacts``, and where :mod:`marl.chipmunk_helper` is built,
compiled begin callbacks do the counting instead: they find the agent by its body and add one,
which is all the Python callbacks do then. A begin callback changes nothing in the collision
itself, so the trajectories are the same to the bit either way.
"""

from __future__ import annotations

import numpy as np
import pymunk
from pymunk._chipmunk import ffi as _ffi
from pymunk._chipmunk import lib as _chipmunk

from marl import chipmunk_helper


class CollisionCounter:
    """Collisions begun per agent of ``space`` between ``agent_type`` shapes and ``wall_type`` or
    other agents (module docstring). Agent shapes carry their index as ``shape.agent_index``."""

    def __init__(self, space: pymunk.Space, agent_type: int, wall_type: int, record_contacts: bool = False):
        self.space, self.agent_type, self.wall_type = space, agent_type, wall_type
        #: Keep the contact point of every collision begun (costs time; renderers want it).
        self.record_contacts = bool(record_contacts)
        #: Collisions begun by each agent (int64, one per agent; see :meth:`count_into`).
        self.counts = np.zeros(0, dtype=np.int64)
        #: Contact points of collisions begun since the last ``contact_points.clear()``.
        self.contact_points: list[tuple[float, float]] = []
        self._bodies: list[pymunk.Body] = []
        self._table = None  # the compiled callbacks' table, when they count
        if self.record_contacts or not chipmunk_helper.available():
            space.on_collision(agent_type, wall_type, begin=self._on_agent_wall)
            space.on_collision(agent_type, agent_type, begin=self._on_agent_agent)
        else:
            self._count_in_c()

    @property
    def in_c(self) -> bool:
        """True when the compiled callbacks count (no Python runs per collision)."""
        return self._table is not None

    def add_agent(self, body: pymunk.Body) -> None:
        """Count for one more agent (index: the number added before it)."""
        self._bodies.append(body)
        self.counts = np.append(self.counts, 0)
        self._refresh()

    def count_into(self, out: np.ndarray) -> None:
        """Keep the counters in ``out`` from now on (int64, one per agent, contiguous: e.g. a batch's
        rows, so K arenas' counters are one array); the counts so far are copied in, and
        :attr:`counts` becomes ``out``. Call it after the last agent is added."""
        if not isinstance(out, np.ndarray) or out.shape != self.counts.shape or out.dtype != np.int64 or not out.flags.c_contiguous:
            raise ValueError(f"out: must be a contiguous int64 array of shape {self.counts.shape}")
        out[:] = self.counts
        self.counts = out
        self._refresh()

    # --- in C ----------------------------------------------------------------------------

    def _count_in_c(self) -> None:
        helper = chipmunk_helper.helper
        self._table = chipmunk_helper.ffi.new("Counters *")
        for kind, count in ((self.wall_type, helper.count_first), (self.agent_type, helper.count_both)):
            handler = _chipmunk.cpSpaceAddCollisionHandler(self.space._space, self.agent_type, kind)
            handler.beginFunc = _ffi.cast("cpCollisionBeginFunc", chipmunk_helper.address(count))
            handler.userData = _ffi.cast("void *", chipmunk_helper.address(self._table))

    def _refresh(self) -> None:
        """Point the compiled callbacks' table at the agents' bodies and at :attr:`counts`."""
        if self._table is None:
            return
        self._handles = np.array([chipmunk_helper.handle(body._body) for body in self._bodies], dtype=np.uintp)
        helper_ffi = chipmunk_helper.ffi
        self._table.n = len(self._handles)
        self._table.bodies = helper_ffi.cast("void *const *", self._handles.ctypes.data)
        self._table.counts = helper_ffi.cast("long long *", self.counts.ctypes.data)

    def __getstate__(self) -> dict:
        # cffi pointers do not pickle, and pymunk's copy of the space keeps no compiled callback.
        state = {name: value for name, value in self.__dict__.items() if name not in ("_table", "_handles")}
        state["_in_c"] = self._table is not None
        return state

    def __setstate__(self, state: dict) -> None:
        in_c = state.pop("_in_c")
        self.__dict__.update(state)
        self._table = None
        if in_c:
            self._count_in_c()
            self._refresh()

    # --- in Python -----------------------------------------------------------------------

    def _record_contact(self, arbiter: pymunk.Arbiter) -> None:
        if not self.record_contacts:
            return
        points = arbiter.contact_point_set.points
        if points:
            p = points[0].point_a
            self.contact_points.append((p.x, p.y))

    def _on_agent_wall(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        self.counts[arbiter.shapes[0].agent_index] += 1
        self._record_contact(arbiter)

    def _on_agent_agent(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        a, b = arbiter.shapes
        self.counts[a.agent_index] += 1
        self.counts[b.agent_index] += 1
        self._record_contact(arbiter)
