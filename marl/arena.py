"""The Pymunk world every env runs in.

An :class:`Arena` owns one ``pymunk.Space`` built from a floor plan: static
boxes for walls and racks (merged into rectangles), a boundary wall around
the plan, and round agents added by the env. Each agent is a dynamic circle
dragged by a *pivot joint* towards an invisible kinematic control body
(Pymunk's "tank" control idiom): the env moves the control bodies once per
env step and then runs the substeps back to back, so Python does no work
between substeps and physics time per env step does not grow with the agent
count. The joint's ``max_force`` caps how hard an agent pushes, so walls and
other agents stop it by real collisions; ``max_bias`` caps its speed.

The arena counts collisions begun (agent-wall and agent-agent; :mod:`marl.collisions`). Envs with
tools add movable boxes (:meth:`Arena.add_box`: heavy rectangles with top-down
floor friction, which can be frozen in place and pinned to an agent by a
joint) and may pin agents where they stand (:meth:`Arena.pin_agents`).
:meth:`Arena.body_states` reads every body's state in one ``pymunk.batch`` call.

What agents perceive of this world is :mod:`marl.sensing`; the pure geometry
both use is :mod:`marl.geometry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk
import pymunk.batch
from pymunk._chipmunk import ffi as _ffi  # pymunk's compiled Chipmunk (pymunk is pinned to 7.x): the
from pymunk._chipmunk import lib as _chipmunk  # same C calls pymunk makes, minus its per-call Python layers

from marl.collisions import CollisionCounter
from marl.floorplan import FloorPlan
from marl.joints import DetachedJoint

#: Pymunk collision types.
WALL_TYPE = 1
AGENT_TYPE = 2
BOX_TYPE = 3

#: Thickness of the boundary wall drawn around the plan (metres).
BOUNDARY = 1.0

#: Share of a joint's position error left after one second: small = a stiff drive
#: that arrives at its target quickly; ``max_speed`` still caps the speed.
ERROR_BIAS = 1e-10


@dataclass(frozen=True)
class AgentSpec:
    """Physical parameters of one round agent.

    radius: body radius in metres (must be < 0.5 so an agent fits a cell).
    mass: kg.
    max_speed: top speed in m/s (the pivot joint's ``max_bias``).
    max_force: the largest force the drive applies, in N (the joint's ``max_force``).
    """

    radius: float = 0.35
    mass: float = 1.0
    max_speed: float = 4.0
    max_force: float = 200.0


@dataclass(frozen=True)
class BoxSpec:
    """Physical parameters of one movable rectangular box, seen from above.

    width, height: side lengths in metres (along the body's x and y axes at angle 0).
    mass: kg.
    friction_force: the floor's sliding friction in N (the largest force the
        box's friction pivot joint to the static body applies): a box pushed
        with less does not move, and a box no longer pushed stops.
    friction_torque: the floor's turning friction in N m (the gear joint's ``max_force``).
    """

    width: float = 0.9
    height: float = 0.9
    mass: float = 4.0
    friction_force: float = 20.0
    friction_torque: float = 5.0


def thinnest_wall(plan: FloorPlan) -> float:
    """The smallest side (m) of the plan's wall rectangles and the boundary slabs around it."""
    boxes = Arena._static_boxes(plan)
    return float(np.minimum(boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]).min())


def check_substep_travel(dt: float, spec: AgentSpec, plan: FloorPlan, what: str = "an agent") -> None:
    """Refuse a substep ``dt`` so long that a body at top speed could end it inside a wall.

    Pymunk finds a contact only after a substep has moved the bodies, so a body may sink
    into a wall by as much as it travels in one substep before it is pushed back out; with
    collisions between bodies adding their pushes, a body travelling more than half its
    radius per substep was measured ending substeps with its centre in a wall or outside the
    arena. The limit is half of the smaller of the body radius and half the thinnest wall
    (a body whose centre passes a wall's middle line is pushed out on the far side).
    """
    travel = spec.max_speed * dt
    wall = thinnest_wall(plan)
    limit = 0.5 * min(spec.radius, 0.5 * wall)
    if travel > limit:
        why = f"half the radius {spec.radius:g} m" if spec.radius <= 0.5 * wall else f"a quarter of the thinnest wall ({wall:g} m)"
        raise ValueError(
            f"dt: {what} at top speed ({spec.max_speed:g} m/s) would travel {travel:.3g} m per substep, more than "
            f"{limit:.3g} m ({why}), and could end a substep inside a wall or outside the arena; "
            f"dt must be <= {limit / spec.max_speed:.4g} here, got {dt!r}"
        )


#: What :meth:`Arena.body_states` reads per body (packed as id | angle, x, y, vx, vy) and its column order.
_BATCH_FIELDS = pymunk.batch.BodyFields.BODY_ID | pymunk.batch.BodyFields.ANGLE | pymunk.batch.BodyFields.POSITION | pymunk.batch.BodyFields.VELOCITY
_BATCH_COLUMNS = np.array([1, 2, 3, 4, 0])

_cpSpaceStep = _chipmunk.cpSpaceStep
_cpBodySetPosition = _chipmunk.cpBodySetPosition
_cpBodySetVelocity = _chipmunk.cpBodySetVelocity
_cpBodyGetPosition = _chipmunk.cpBodyGetPosition


class _BodyReader:
    """What ``pymunk.batch.get_space_bodies`` does, set up once: one Buffer and one C request
    for every arena of the process (a read copies its rows out at once, so one buffer serves
    all; pymunk never frees a Buffer's native arrays, so one per arena or per reset would leak).
    One thread reads at a time: an env is stepped by one thread, and each process has its own reader."""

    def __init__(self):
        self.buffer = pymunk.batch.Buffer()
        self._request = _ffi.new("pmBatchedData *")
        self._request.fields = int(_BATCH_FIELDS.value)
        self._request.floatArray = self.buffer._float_arr
        self._request.intArray = self.buffer._int_arr
        self._iterate = _ffi.addressof(_chipmunk, "pmSpaceBodyGetIteratorFuncBatched")

    def read(self, space: pymunk.Space) -> tuple[bytes, np.ndarray]:
        """(body ids in the space's order as bytes, the packed float data as a fresh array)."""
        self.buffer.clear()
        _chipmunk.cpSpaceEachBody(space._space, self._iterate, self._request)
        return bytes(self.buffer.int_buf()), np.frombuffer(self.buffer.float_buf(), dtype=np.float64)


_BODY_READER = _BodyReader()

#: Speed (m/s and rad/s) at which a frozen box is pulled back to where it was frozen.
FREEZE_BIAS = 1.0


class Arena:
    """A Pymunk space with static walls from ``plan`` and round, joint-driven agents."""

    def __init__(self, plan: FloorPlan, dt: float = 0.05, record_contacts: bool = False, walls: np.ndarray | None = None):
        """``walls``: the plan's static rectangles (K, 4) when not its whole wall cells
        (e.g. :func:`marl.floorplan.thin_wall_rectangles`)."""
        self.plan = plan
        self.dt = float(dt)
        self.space = pymunk.Space()
        self.space.collision_slop = 0.005
        self.space.iterations = 10
        self.bodies: list[pymunk.Body] = []
        self.shapes: list[pymunk.Circle] = []
        self.controls: list[pymunk.Body] = []
        self._body_handles: list = []
        self._control_handles: list = []
        #: Each agent's drive (the pivot joint to its control body), e.g. to pin it with ``max_force = inf``.
        self.drives: list[pymunk.PivotJoint] = []
        #: Movable boxes (see :meth:`add_box`): bodies, their floor-friction joints, half extents.
        self.box_bodies: list[pymunk.Body] = []
        self.box_frictions: list[tuple[pymunk.PivotJoint, pymunk.GearJoint]] = []
        self.box_specs: list[BoxSpec] = []
        self.box_half_extents = np.zeros((0, 2))
        self._batch_rows: tuple | None = None
        self.radii = np.zeros(0)
        self._controls_moving = False  # True once drive_with_velocity gave control bodies a velocity
        self._max_speeds: list[float] = []  # each agent's top speed (its drive's max_bias)
        self._max_forces: list[float] = []  # each agent's own drive force, restored by unpin_agents
        self._catching_up = True  # False while drive_with_velocity(catch_up=False) holds the drives' bias at 0
        self._agent_masses: list[float] = []
        self._pins: list[tuple[int, tuple[float, float]]] = []  # (agent, where its control body is parked)
        #: Counts every pin_agents / unpin_agents call (a batch refreshes its copy of the pins when it moves).
        self.pins_version = 0
        self._rigid_pins = False
        self._rigid_boxes: set[int] = set()
        self.static_boxes = self._static_boxes(plan, walls)
        for x0, y0, x1, y1 in self.static_boxes:
            shape = pymunk.Poly(self.space.static_body, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
            shape.collision_type = WALL_TYPE  # friction and elasticity: Chipmunk's defaults, 0
            self.space.add(shape)
        #: The collisions each agent begins (and, with ``record_contacts``, where: renderers draw them).
        self.collisions = CollisionCounter(self.space, AGENT_TYPE, WALL_TYPE, record_contacts)

    # --- construction --------------------------------------------------------------

    @staticmethod
    def _static_boxes(plan: FloorPlan, walls: np.ndarray | None = None) -> np.ndarray:
        """Wall rectangles of the plan (or ``walls``) plus the four boundary slabs, (K, 4) x0 y0 x1 y1."""
        w, h, b = plan.width, plan.height, BOUNDARY
        boundary = np.array(
            [[-b, -b, w + b, 0.0], [-b, h, w + b, h + b], [-b, 0.0, 0.0, h], [w, 0.0, w + b, h]]
        )
        return np.vstack([plan.wall_rectangles if walls is None else np.asarray(walls, dtype=np.float64).reshape(-1, 4), boundary])

    def add_agent(self, position: tuple[float, float], spec: AgentSpec) -> int:
        """Add a round agent at ``position``; returns its index (insertion order)."""
        index = len(self.bodies)
        body = pymunk.Body(spec.mass, math.inf)  # no spin: top-down robots on wheels
        body.position = position
        shape = pymunk.Circle(body, spec.radius)
        shape.collision_type = AGENT_TYPE  # friction and elasticity: Chipmunk's defaults, 0
        shape.agent_index = index
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position = position
        joint = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
        joint.max_bias = spec.max_speed
        joint.max_force = spec.max_force
        joint.error_bias = ERROR_BIAS  # fix position error quickly; max_bias caps the speed
        self.space.add(body, shape, control, joint)
        self.drives.append(joint)
        self._max_forces.append(joint.max_force)
        self._agent_masses.append(spec.mass)
        self._body_handles.append(body._body)  # Chipmunk's own pointers, for the hot per-step calls
        self._control_handles.append(control._body)
        self._max_speeds.append(joint.max_bias)
        self.bodies.append(body)
        self.shapes.append(shape)
        self.controls.append(control)
        self.radii = np.append(self.radii, spec.radius)
        self.collisions.add_agent(body)
        return index

    # --- collision bookkeeping (marl.collisions) -----------------------------------------

    @property
    def collisions_begun(self) -> np.ndarray:
        """(N,) collisions begun by each agent so far (agent-wall and agent-agent)."""
        return self.collisions.counts

    @property
    def contact_points(self) -> list[tuple[float, float]]:
        """Contact points of collisions begun since :meth:`clear_events` (``record_contacts`` only)."""
        return self.collisions.contact_points

    @property
    def record_contacts(self) -> bool:
        return self.collisions.record_contacts

    def count_collisions_into(self, out: np.ndarray) -> None:
        """Keep the agents' collision counters in ``out`` from now on (:meth:`marl.collisions.CollisionCounter.count_into`)."""
        self.collisions.count_into(out)

    def clear_events(self) -> None:
        """Forget the contact points recorded so far (the counters keep counting)."""
        self.collisions.contact_points.clear()

    def __getstate__(self) -> dict:
        # cffi pointers do not pickle; the space pickles through pymunk (which copies its bodies), and
        # the joints rigid pins and locks took out of it through their descriptions (marl.joints).
        state = {name: value for name, value in self.__dict__.items() if name not in ("_body_handles", "_control_handles")}
        state["drives"] = [DetachedJoint.of(drive) for drive in self.drives]
        state["box_frictions"] = [tuple(DetachedJoint.of(joint) for joint in joints) for joints in self.box_frictions]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._body_handles = [body._body for body in self.bodies]
        self._control_handles = [control._body for control in self.controls]

    # --- control and stepping ----------------------------------------------------------

    def drive_to(self, targets: np.ndarray) -> None:
        """Park every agent's control body at its target point (agents follow at top speed)."""
        if self._controls_moving:
            for control in self.controls:
                control.velocity = (0.0, 0.0)
            self._controls_moving = False
        self._set_catch_up(True)
        for control, point in zip(self._control_handles, targets.tolist()):
            _cpBodySetPosition(control, point)
        self._hold_pins()

    def drive_with_velocity(self, velocities: np.ndarray, catch_up: bool = True) -> None:
        """Move every control body from its agent's position at the given velocity (pinned agents stay put).

        ``catch_up=True``: an agent held back (by a wall, say) catches up with its control body
        afterwards at up to ``max_speed`` on top of the commanded velocity. ``catch_up=False``:
        the drive matches velocities only (its bias is 0), so an agent never moves faster
        than it is told, and no position error builds up against a wall.
        """
        for body, control, velocity in zip(self._body_handles, self._control_handles, velocities.tolist()):
            _cpBodySetPosition(control, _cpBodyGetPosition(body))
            _cpBodySetVelocity(control, velocity)
        self._controls_moving = True
        self._set_catch_up(catch_up)
        self._hold_pins()

    def _set_catch_up(self, catch_up: bool) -> None:
        """Give the drives their speed-capped position correction back, or (False) switch it off
        for every agent that is not pinned."""
        if catch_up and self._catching_up:
            return
        pinned = {i for i, _ in self._pins}
        for i, drive in enumerate(self.drives):
            drive.max_bias = self._max_speeds[i] if (catch_up or i in pinned) else 0.0
        self._catching_up = catch_up

    def pin_agents(self, indices, rigid: bool = False) -> None:
        """Hold agents ``indices`` where they stand until :meth:`unpin_agents`.

        Their drives become unbreakable (``max_force = inf``) and their control bodies stay
        parked on the spot whatever the drive commands say, so nothing the env or other
        bodies do moves them far (hide-and-seek's frozen seekers). ``rigid``: the bodies
        become kinematic as well (infinitely heavy, velocity 0), so nothing moves them at
        all; their drives leave the space meanwhile (a joint between two bodies of infinite
        mass is undefined).
        """
        self.unpin_agents()
        self.pins_version += 1
        for i in indices:
            self.drives[i].max_force = math.inf
        self._pins = [(i, tuple(self.bodies[i].position)) for i in indices]
        self._rigid_pins = bool(rigid)
        if rigid:
            for i in indices:
                body = self.bodies[i]
                self.space.remove(self.drives[i])
                body.body_type = pymunk.Body.KINEMATIC
                body.velocity = (0.0, 0.0)

    def unpin_agents(self) -> None:
        """Give every pinned agent its own drive force back and let its control body move again."""
        self.pins_version += 1
        for i, _ in self._pins:
            self.drives[i].max_force = self._max_forces[i]
            if self._rigid_pins:
                body = self.bodies[i]
                body.body_type = pymunk.Body.DYNAMIC
                body.mass, body.moment = self._agent_masses[i], math.inf
                self.drives[i] = DetachedJoint.built(self.drives[i])
                self.space.add(self.drives[i])
        self._pins = []
        self._rigid_pins = False

    @property
    def pinned(self) -> list[int]:
        """Indices of the agents :meth:`pin_agents` holds now."""
        return [i for i, _ in self._pins]

    def _hold_pins(self) -> None:
        for i, xy in self._pins:
            control = self.controls[i]
            control.position = xy
            control.velocity = (0.0, 0.0)

    # --- movable boxes ---------------------------------------------------------------

    def add_box(self, position: tuple[float, float], spec: BoxSpec, angle: float = 0.0) -> int:
        """Add a heavy dynamic rectangle with top-down floor friction; returns its box index.

        Floor friction is Pymunk's top-down idiom: a pivot joint and a gear joint
        to the static body with ``max_bias = 0`` (they only ever brake, never
        pull back) whose ``max_force`` is the friction force and torque.
        """
        index = len(self.box_bodies)
        size = (spec.width, spec.height)
        body = pymunk.Body(spec.mass, pymunk.moment_for_box(spec.mass, size))
        body.position = position
        body.angle = angle
        shape = pymunk.Poly.create_box(body, size)
        shape.collision_type = BOX_TYPE  # friction and elasticity: Chipmunk's defaults, 0
        shape.box_index = index
        static = self.space.static_body
        pivot = pymunk.PivotJoint(static, body, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias = 0.0
        pivot.max_force = spec.friction_force
        gear = pymunk.GearJoint(static, body, 0.0, 1.0)
        gear.max_bias = 0.0
        gear.max_force = spec.friction_torque
        self.space.add(body, shape, pivot, gear)
        self.box_bodies.append(body)
        self.box_frictions.append((pivot, gear))
        self.box_specs.append(spec)
        self.box_half_extents = np.vstack([self.box_half_extents, [0.5 * spec.width, 0.5 * spec.height]])
        return index

    def freeze_box(self, index: int, rigid: bool = False) -> None:
        """Hold box ``index`` where it is: its friction joints become unbreakable and pull it back.

        ``rigid``: the body becomes kinematic instead (infinitely heavy, velocity 0: it
        does not move or turn at all, whatever pushes it); its friction joints leave the
        space until :meth:`unfreeze_box`.
        """
        body = self.box_bodies[index]
        if rigid:
            self.space.remove(*self.box_frictions[index])
            body.body_type = pymunk.Body.KINEMATIC
            body.velocity = (0.0, 0.0)
            body.angular_velocity = 0.0
            # Chipmunk moves a body by (v + v_bias) * dt at the start of each substep, v_bias being
            # the last solve's penetration / joint correction, which setting the velocity leaves
            # alone: a box locked while pushed would still slide and turn through the first
            # substep (5 mm, 0.016 rad seen; issue 31). Integrating over dt = 0 clears the bias
            # (cpBodyUpdatePosition zeroes it) and moves nothing, so the box is frozen where it is
            # at the start of the step, as the lock rule says.
            pymunk.Body.update_position(body, 0.0)
            self._rigid_boxes.add(index)
            return
        pivot, gear = self.box_frictions[index]
        body.velocity = (0.0, 0.0)
        body.angular_velocity = 0.0
        pivot.anchor_a = tuple(body.position)  # the static body sits at the origin: local = world
        pivot.anchor_b = (0.0, 0.0)
        gear.phase = body.angle
        for joint in (pivot, gear):
            joint.max_force = math.inf
            joint.max_bias = FREEZE_BIAS

    def unfreeze_box(self, index: int) -> None:
        """Give box ``index`` its ordinary floor friction back."""
        pivot, gear = self.box_frictions[index]
        spec = self.box_specs[index]
        if index in self._rigid_boxes:
            self._rigid_boxes.discard(index)
            body = self.box_bodies[index]
            body.body_type = pymunk.Body.DYNAMIC
            body.mass = spec.mass
            body.moment = pymunk.moment_for_box(spec.mass, (spec.width, spec.height))
            self.box_frictions[index] = pivot, gear = DetachedJoint.built(pivot), DetachedJoint.built(gear)
            self.space.add(pivot, gear)
            return
        pivot.max_force, gear.max_force = spec.friction_force, spec.friction_torque
        pivot.max_bias = gear.max_bias = 0.0

    def join_agent_to_box(
        self, agent: int, box: int, max_force: float, max_torque: float | None = None
    ) -> tuple[pymunk.Constraint, ...]:
        """Pin agent ``agent`` to box ``box`` where they are now (a pivot at the agent's centre).

        ``max_torque=None``: the box may still turn about that point. Otherwise a gear joint
        also holds the box at its present angle (the agent never spins, so this is the
        box's own angle; :meth:`turn_held_box` turns it), with at most ``max_torque`` N m.
        ``max_force`` caps the pivot's pull. Returns the joints, for :meth:`turn_held_box`
        and :meth:`remove_joints`.
        """
        a, b = self.bodies[agent], self.box_bodies[box]
        pivot = pymunk.PivotJoint(a, b, tuple(a.position))
        pivot.max_force = max_force
        pivot.collide_bodies = True
        joints: tuple[pymunk.Constraint, ...] = (pivot,)
        if max_torque is not None:
            gear = pymunk.GearJoint(a, b, b.angle - a.angle, 1.0)
            gear.max_force = max_torque
            gear.collide_bodies = True
            joints = (pivot, gear)
        self.space.add(*joints)
        return joints

    @staticmethod
    def turn_held_box(joints: tuple[pymunk.Constraint, ...], angle: float) -> None:
        """Turn the angle a weld grab (:meth:`join_agent_to_box` with a torque) holds its box at by ``angle`` rad."""
        if len(joints) > 1:
            joints[1].phase += angle

    def remove_joints(self, joints: tuple[pymunk.Constraint, ...]) -> None:
        self.space.remove(*joints)

    def box_wall_overlap(self, index: int) -> float:
        """How deep (m) box ``index`` overlaps the walls now: 0.0 when it touches none."""
        shape = next(iter(self.box_bodies[index].shapes))
        depth = 0.0
        for info in self.space.shape_query(shape):
            if info.shape.body.body_type == pymunk.Body.STATIC:
                for point in info.contact_point_set.points:
                    depth = max(depth, -point.distance)
        return depth

    def body_states(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 5) agent rows and (B, 5) box rows of ``x, y, vx, vy, angle``, read in ONE Pymunk batch call.

        ``pymunk.batch`` copies every body's state into one buffer in C, so the
        cost hardly grows with the body count (a Python loop over bodies costs
        about a microsecond per body). Rows come back in agent / box index order
        whatever order Pymunk keeps its bodies in (checked by body id each call).
        """
        ids, packed = _BODY_READER.read(self.space)
        n_agents = len(self.bodies)
        if self._batch_rows is None or self._batch_rows[0] != ids or self._batch_rows[2] != n_agents:
            order = np.frombuffer(ids, dtype=np.int64).tolist()
            where = {body_id: k for k, body_id in enumerate(order)}
            rows = np.array([where[b.id] for b in self.bodies + self.box_bodies], dtype=np.int64)
            # Packed per body: angle, x, y, vx, vy; take x, y, vx, vy, angle of our bodies in one gather.
            self._batch_rows = (ids, (rows[:, None] * 5 + _BATCH_COLUMNS[None, :]).reshape(-1), n_agents)
        _, take, n_agents = self._batch_rows
        data = packed.take(take).reshape(-1, 5)
        return data[:n_agents], data[n_agents:]

    def step(self, substeps: int) -> None:
        """Advance the physics by ``substeps`` fixed steps of ``dt``, back to back.

        The first substep is Pymunk's own ``Space.step`` (it checks new bodies and runs the
        deferred additions, removals and post-step callbacks); the rest call Chipmunk's
        ``cpSpaceStep`` directly, skipping Pymunk's per-call Python bookkeeping (about a
        third of the cost of a substep with a handful of bodies). That is the same C call
        Pymunk makes, so the result is the same to the bit; it holds because the arena's own
        collision callbacks only count and never add or remove objects (should anything be
        pending, the remaining substeps go through ``Space.step`` again).
        """
        space, dt = self.space, self.dt
        if substeps < 1:
            return
        space.step(dt)
        raw, handle = _cpSpaceStep, space._space
        for done in range(1, substeps):
            if space._add_later or space._remove_later or space._post_step_callbacks:
                for _ in range(done, substeps):
                    space.step(dt)
                return
            space._locked = True
            try:
                raw(handle, dt)
            finally:
                space._locked = False
        space._removed_shapes.clear()

    def raw_drive_ready(self, velocity: bool = False) -> bool:
        """True when driving and stepping need none of pymunk's Python layer: nothing waits to be
        checked, added or removed and no post-step callback; for the position drive
        (:meth:`drive_to`) no pinned agent and control bodies at rest, for the velocity drive
        (:meth:`drive_with_velocity` with ``catch_up=True``) pins are fine (the C loop holds them
        too). Then Chipmunk's own functions do exactly what those methods and :meth:`step` do
        (:mod:`marl.batch_physics` calls them from C)."""
        space = self.space
        if space._bodies_to_check or space._add_later or space._remove_later or space._post_step_callbacks:
            return False
        if not self._catching_up:
            return False
        return velocity or not (self._pins or self._controls_moving)

    @staticmethod
    def begin_raw_steps(arenas: list["Arena"], velocity: bool = False) -> list[bool]:
        """For each arena, whether it is :meth:`raw_drive_ready`; those that are and have Python
        collision callbacks are locked as ``Space.step`` locks a space while Chipmunk steps (a
        callback then defers additions). Arenas counting collisions in C have none."""
        ready = [arena.raw_drive_ready(velocity) for arena in arenas]
        for arena, raw in zip(arenas, ready):
            if raw and arena.space._handlers:  # only a Python callback could touch the space meanwhile
                arena.space._locked = True
        return ready

    @staticmethod
    def mark_velocity_driven(arenas: list["Arena"], driven: list[bool]) -> None:
        """Record that C drove these arenas' control bodies with velocities (:meth:`drive_with_velocity`'s state)."""
        for arena, yes in zip(arenas, driven):
            if yes:
                arena._controls_moving = True

    def pin_table(self) -> list[tuple[int, tuple[float, float]]]:
        """The pinned agents and where each is held: (index, (x, y)); :attr:`pins_version` counts changes."""
        return list(self._pins)

    @staticmethod
    def end_raw_steps(arenas: list["Arena"], ready: list[bool]) -> None:
        """Undo :meth:`begin_raw_steps` after the raw calls (as ``Space.step`` ends a step)."""
        for arena, raw in zip(arenas, ready):
            if raw and arena.space._handlers:
                space = arena.space
                space._locked = False
                space._removed_shapes.clear()
                if space._add_later or space._remove_later or space._post_step_callbacks:
                    # Only a callback can defer work, and the arena's own only count; Space.step
                    # would have run it between substeps, so the raw steps would have diverged.
                    raise RuntimeError("a collision callback changed the space during raw substeps; step it with Arena.step")

    def positions(self) -> np.ndarray:
        """(N, 2) agent centres, a copy (from :meth:`body_states`)."""
        return self.body_states()[0][:, :2].copy()
