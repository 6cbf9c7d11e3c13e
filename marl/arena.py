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

The arena also counts collisions begun (agent-wall and agent-agent) and casts
batched range-finder rays in numpy against the same geometry, which is far
cheaper than one Pymunk segment query per ray.

Envs with tools add movable boxes (:meth:`Arena.add_box`: heavy rectangles
with top-down floor friction, which can be frozen in place and pinned to an
agent by a joint) and perceive through :class:`Senses`: rays around each
agent's heading plus line of sight and vision cones between agents and boxes,
blocked by walls and by the (rotated) boxes, all in one numpy batch.
:meth:`Arena.body_states` reads every body's state in one ``pymunk.batch`` call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk
import pymunk.batch

from marl import kernels
from marl.floorplan import FloorPlan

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


#: What :meth:`Arena.body_states` reads per body (packed as id | angle, x, y, vx, vy) and its column order.
_BATCH_FIELDS = pymunk.batch.BodyFields.BODY_ID | pymunk.batch.BodyFields.ANGLE | pymunk.batch.BodyFields.POSITION | pymunk.batch.BodyFields.VELOCITY
_BATCH_COLUMNS = np.array([1, 2, 3, 4, 0])

#: Speed (m/s and rad/s) at which a frozen box is pulled back to where it was frozen.
FREEZE_BIAS = 1.0


class Arena:
    """A Pymunk space with static walls from ``plan`` and round, joint-driven agents."""

    def __init__(self, plan: FloorPlan, dt: float = 0.05, record_contacts: bool = False):
        self.plan = plan
        #: Keep the contact point of every collision begun (costs time; renderers want it).
        self.record_contacts = record_contacts
        self.dt = float(dt)
        self.space = pymunk.Space()
        self.space.collision_slop = 0.005
        self.space.iterations = 10
        self.bodies: list[pymunk.Body] = []
        self.shapes: list[pymunk.Circle] = []
        self.controls: list[pymunk.Body] = []
        #: Each agent's drive (the pivot joint to its control body), e.g. to pin it with ``max_force = inf``.
        self.drives: list[pymunk.PivotJoint] = []
        #: Movable boxes (see :meth:`add_box`): bodies, their floor-friction joints, half extents.
        self.box_bodies: list[pymunk.Body] = []
        self.box_frictions: list[tuple[pymunk.PivotJoint, pymunk.GearJoint]] = []
        self.box_specs: list[BoxSpec] = []
        self.box_half_extents = np.zeros((0, 2))
        self._batch_buffer = pymunk.batch.Buffer()
        self._batch_rows: tuple | None = None
        self.radii = np.zeros(0)
        self._controls_moving = False  # True once drive_with_velocity gave control bodies a velocity
        self.static_boxes = self._static_boxes(plan)
        for x0, y0, x1, y1 in self.static_boxes:
            shape = pymunk.Poly(self.space.static_body, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
            shape.collision_type = WALL_TYPE
            shape.friction = 0.0
            shape.elasticity = 0.0
            self.space.add(shape)
        self.collisions_begun = np.zeros(0, dtype=np.int64)
        #: Contact points of collisions begun since :meth:`clear_events` (for rendering).
        self.contact_points: list[tuple[float, float]] = []
        self.space.on_collision(AGENT_TYPE, WALL_TYPE, begin=self._on_agent_wall)
        self.space.on_collision(AGENT_TYPE, AGENT_TYPE, begin=self._on_agent_agent)

    # --- construction --------------------------------------------------------------

    @staticmethod
    def _static_boxes(plan: FloorPlan) -> np.ndarray:
        """Wall rectangles of the plan plus the four boundary slabs, (K, 4) x0 y0 x1 y1."""
        w, h, b = plan.width, plan.height, BOUNDARY
        boundary = np.array(
            [[-b, -b, w + b, 0.0], [-b, h, w + b, h + b], [-b, 0.0, 0.0, h], [w, 0.0, w + b, h]]
        )
        return np.vstack([plan.wall_rectangles, boundary])

    def add_agent(self, position: tuple[float, float], spec: AgentSpec) -> int:
        """Add a round agent at ``position``; returns its index (insertion order)."""
        index = len(self.bodies)
        body = pymunk.Body(spec.mass, math.inf)  # no spin: top-down robots on wheels
        body.position = position
        shape = pymunk.Circle(body, spec.radius)
        shape.collision_type = AGENT_TYPE
        shape.friction = 0.0
        shape.elasticity = 0.0
        shape.agent_index = index
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position = position
        joint = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
        joint.max_bias = spec.max_speed
        joint.max_force = spec.max_force
        joint.error_bias = ERROR_BIAS  # fix position error quickly; max_bias caps the speed
        self.space.add(body, shape, control, joint)
        self.drives.append(joint)
        self.bodies.append(body)
        self.shapes.append(shape)
        self.controls.append(control)
        self.radii = np.append(self.radii, spec.radius)
        self.collisions_begun = np.append(self.collisions_begun, 0)
        return index

    # --- collision bookkeeping -------------------------------------------------------

    def _record_contact(self, arbiter: pymunk.Arbiter) -> None:
        if not self.record_contacts:
            return
        points = arbiter.contact_point_set.points
        if points:
            p = points[0].point_a
            self.contact_points.append((p.x, p.y))

    def _on_agent_wall(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        self.collisions_begun[arbiter.shapes[0].agent_index] += 1
        self._record_contact(arbiter)

    def _on_agent_agent(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        a, b = arbiter.shapes
        self.collisions_begun[a.agent_index] += 1
        self.collisions_begun[b.agent_index] += 1
        self._record_contact(arbiter)

    def clear_events(self) -> None:
        """Forget the contact points recorded so far (the counters keep counting)."""
        self.contact_points.clear()

    # --- control and stepping ----------------------------------------------------------

    def drive_to(self, targets: np.ndarray) -> None:
        """Park every agent's control body at its target point (agents follow at top speed)."""
        if self._controls_moving:
            for control in self.controls:
                control.velocity = (0.0, 0.0)
            self._controls_moving = False
        for control, point in zip(self.controls, targets.tolist()):
            control.position = point

    def drive_with_velocity(self, velocities: np.ndarray) -> None:
        """Move every control body from its agent's position at the given velocity."""
        for body, control, (vx, vy) in zip(self.bodies, self.controls, velocities.tolist()):
            control.position = body.position
            control.velocity = (vx, vy)
        self._controls_moving = True

    def place(self, index: int, position: tuple[float, float]) -> None:
        """Put agent ``index`` (and its control body) at ``position``, at rest."""
        body, control = self.bodies[index], self.controls[index]
        body.position = position
        body.velocity = (0.0, 0.0)
        control.position = position
        control.velocity = (0.0, 0.0)
        self.space.reindex_shapes_for_body(body)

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
        shape.collision_type = BOX_TYPE
        shape.friction = 0.0
        shape.elasticity = 0.0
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

    def freeze_box(self, index: int) -> None:
        """Hold box ``index`` where it is: its friction joints become unbreakable and pull it back."""
        body = self.box_bodies[index]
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
        pivot.max_force, gear.max_force = spec.friction_force, spec.friction_torque
        pivot.max_bias = gear.max_bias = 0.0

    def join_agent_to_box(self, agent: int, box: int, max_force: float) -> pymunk.PivotJoint:
        """Pin agent ``agent`` to box ``box`` where they are now (a pivot at the agent's centre).

        The box may still turn about that point; ``max_force`` caps the joint's pull.
        Remove the joint with :meth:`remove_joint`.
        """
        a, b = self.bodies[agent], self.box_bodies[box]
        joint = pymunk.PivotJoint(a, b, tuple(a.position))
        joint.max_force = max_force
        joint.collide_bodies = True
        self.space.add(joint)
        return joint

    def remove_joint(self, joint: pymunk.Constraint) -> None:
        self.space.remove(joint)

    def place_box(self, index: int, position: tuple[float, float], angle: float = 0.0) -> None:
        """Put box ``index`` at ``position`` and ``angle``, at rest."""
        body = self.box_bodies[index]
        body.position = position
        body.angle = angle
        body.velocity = (0.0, 0.0)
        body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(body)

    def body_states(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 5) agent rows and (B, 5) box rows of ``x, y, vx, vy, angle``, read in ONE Pymunk batch call.

        ``pymunk.batch`` copies every body's state into one buffer in C, so the
        cost hardly grows with the body count (a Python loop over bodies costs
        about a microsecond per body). Rows come back in agent / box index order
        whatever order Pymunk keeps its bodies in (checked by body id each call).
        """
        buf = self._batch_buffer
        buf.clear()
        pymunk.batch.get_space_bodies(self.space, _BATCH_FIELDS, buf)
        ids = bytes(buf.int_buf())
        n_agents = len(self.bodies)
        if self._batch_rows is None or self._batch_rows[0] != ids or self._batch_rows[2] != n_agents:
            order = np.frombuffer(ids, dtype=np.int64).tolist()
            where = {body_id: k for k, body_id in enumerate(order)}
            rows = np.array([where[b.id] for b in self.bodies + self.box_bodies], dtype=np.int64)
            # Packed per body: angle, x, y, vx, vy; take x, y, vx, vy, angle of our bodies in one gather.
            self._batch_rows = (ids, (rows[:, None] * 5 + _BATCH_COLUMNS[None, :]).reshape(-1), n_agents)
        _, take, n_agents = self._batch_rows
        data = np.frombuffer(buf.float_buf(), dtype=np.float64).take(take).reshape(-1, 5)
        return data[:n_agents], data[n_agents:]

    def box_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(B, 2) box centres, (B, 2) velocities and (B,) angles, read in one pass."""
        state = np.array(
            [(*b.position, *b.velocity, b.angle) for b in self.box_bodies], dtype=np.float64
        ).reshape(-1, 5)
        return state[:, :2], state[:, 2:4], state[:, 4]

    def step(self, substeps: int) -> None:
        """Advance the physics by ``substeps`` fixed steps of ``dt``, back to back."""
        step, dt = self.space.step, self.dt
        for _ in range(substeps):
            step(dt)

    def positions_and_velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) centres and (N, 2) velocities, read in one pass."""
        state = np.array(
            [(*b.position, *b.velocity) for b in self.bodies], dtype=np.float64
        ).reshape(-1, 4)
        return state[:, :2], state[:, 2:]

    def positions(self) -> np.ndarray:
        """(N, 2) agent centres."""
        return np.array([tuple(b.position) for b in self.bodies], dtype=np.float64).reshape(-1, 2)

    def velocities(self) -> np.ndarray:
        """(N, 2) agent velocities."""
        return np.array([tuple(b.velocity) for b in self.bodies], dtype=np.float64).reshape(-1, 2)

    # --- batched ray casts ---------------------------------------------------------------

    def cast_rays(
        self,
        origins: np.ndarray,
        directions: np.ndarray,
        max_range: float,
        circle_centres: np.ndarray | None = None,
        circle_radii: np.ndarray | None = None,
        ignore_circle: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cast M rays at once against the static boxes and a set of circles.

        ``origins`` and ``directions`` are (M, 2); directions must be unit
        vectors. ``ignore_circle`` (M,) names, per ray, a circle to skip (the
        agent casting it; -1 for none). Returns ``(static, circles)``: the
        distance along each ray to the first static box and to the first
        circle, ``max_range`` where nothing is hit within range.
        """
        static = ray_box_distances(origins, directions, self.static_boxes, max_range)
        if circle_centres is None or len(circle_centres) == 0:
            return static, np.full(len(origins), float(max_range))
        skip = None
        if ignore_circle is not None:
            skip = np.arange(len(circle_centres))[None, :] == np.asarray(ignore_circle)[:, None]
        circles = ray_circle_distances(origins, directions, circle_centres, circle_radii, max_range, skip)
        return static, circles


class RayFan:
    """Range-finder rays in fixed world directions, cast from every agent at once.

    Everything that does not change between calls (the tiled directions, their
    inverses for the slab test, which circle each ray must skip) is computed
    once here, so a call is a handful of numpy operations for all agents' rays.
    """

    def __init__(self, n_agents: int, n_rays: int, max_range: float):
        angles = 2.0 * np.pi * np.arange(n_rays) / max(n_rays, 1)
        # Angles turn from east towards north; y grows south, hence the minus.
        self.directions = np.tile(np.stack([np.cos(angles), -np.sin(angles)], axis=1), (n_agents, 1))
        self.inverse = inverse_directions(self.directions)
        self.n_agents, self.n_rays, self.max_range = n_agents, n_rays, float(max_range)
        owner = np.repeat(np.arange(n_agents), n_rays)
        self.skip_own = owner[:, None] == np.arange(n_agents)[None, :]

    def cast(self, arena: Arena, centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n_agents, n_rays) distances to the nearest static box and to the nearest other agent.

        Runs the compiled kernel of :mod:`marl.kernels`, or numpy where numba cannot be imported.
        """
        if kernels.available():
            return kernels.cast_rays(centres, radii, self.directions, self.inverse, arena.static_boxes, self.n_rays, self.max_range)
        return self.cast_numpy(arena, centres, radii)

    def cast_numpy(self, arena: Arena, centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The numpy path of :meth:`cast` (always available; the reference the kernel is tested against)."""
        origins = np.repeat(centres, self.n_rays, axis=0)
        static = ray_box_distances(origins, self.directions, arena.static_boxes, self.max_range, self.inverse)
        agents = ray_circle_distances(
            origins, self.directions, centres, radii, self.max_range, self.skip_own
        )
        shape = (self.n_agents, self.n_rays)
        return static.reshape(shape), agents.reshape(shape)


def inverse_directions(directions: np.ndarray) -> np.ndarray:
    """1 / direction per component, with exact zeros nudged so the slab test needs no special case."""
    return 1.0 / np.where(np.abs(directions) < 1e-12, 1e-12, directions)


def ray_box_distances(
    origins: np.ndarray,
    directions: np.ndarray,
    boxes: np.ndarray,
    max_range: float,
    inverse: np.ndarray | None = None,
) -> np.ndarray:
    """Distance along each ray to the nearest axis-aligned box (slab method), capped at ``max_range``.

    ``boxes`` is (K, 4) ``x0, y0, x1, y1``; ``inverse`` may pass precomputed
    :func:`inverse_directions`. A ray starting inside a box reports 0.
    """
    inv = inverse_directions(directions) if inverse is None else inverse
    tx0 = (boxes[:, 0] - origins[:, 0:1]) * inv[:, 0:1]  # (M, K) each
    tx1 = (boxes[:, 2] - origins[:, 0:1]) * inv[:, 0:1]
    ty0 = (boxes[:, 1] - origins[:, 1:2]) * inv[:, 1:2]
    ty1 = (boxes[:, 3] - origins[:, 1:2]) * inv[:, 1:2]
    t_near = np.maximum(np.maximum(np.minimum(tx0, tx1), np.minimum(ty0, ty1)), 0.0)
    t_far = np.minimum(np.maximum(tx0, tx1), np.maximum(ty0, ty1))
    t_near[t_far < t_near] = np.inf
    return np.minimum(t_near.min(axis=1), max_range)


def ray_circle_distances(
    origins: np.ndarray,
    directions: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    max_range: float,
    skip: np.ndarray | None = None,
) -> np.ndarray:
    """Distance along each ray to the nearest circle it enters, capped at ``max_range``.

    ``skip`` is an optional (M, N) mask of ray-circle pairs to ignore.
    """
    ocx = centres[None, :, 0] - origins[:, 0:1]  # (M, N)
    ocy = centres[None, :, 1] - origins[:, 1:2]
    b = ocx * directions[:, 0:1] + ocy * directions[:, 1:2]
    c = ocx * ocx + ocy * ocy - np.asarray(radii)[None, :] ** 2
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    t = np.where(c <= 0.0, 0.0, b - root)  # origin inside the circle -> 0
    miss = (disc < 0.0) | (t < 0.0)
    if skip is not None:
        miss |= skip
    t[miss] = np.inf
    return np.minimum(t.min(axis=1), max_range)


# --- rotated rectangles, segments, line of sight and vision cones ---------------------------

#: Corners of the unit square in the order they are joined into edges.
_UNIT_CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
_NEXT_CORNER = np.array([1, 2, 3, 0])
#: Edge k of a rectangle (corner k to k+1) as multiples of its half axes u (row 0) and v (row 1).
_EDGE_UV = np.array([[2.0, 0.0, -2.0, 0.0], [0.0, 2.0, 0.0, -2.0]])


def heading_vectors(headings: np.ndarray) -> np.ndarray:
    """Unit vectors (N, 2) of headings in radians, measured from east towards north on the page.

    The world's y grows south, so the vector of angle ``a`` is ``(cos a, -sin a)``
    (the convention :class:`RayFan` uses too).
    """
    headings = np.asarray(headings, dtype=np.float64)
    return np.stack([np.cos(headings), -np.sin(headings)], axis=-1)


def rectangle_corners(centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray) -> np.ndarray:
    """(K, 4, 2) world corners of K rectangles rotated by Pymunk body ``angles``."""
    local = _UNIT_CORNERS[None, :, :] * np.asarray(half_extents, dtype=np.float64)[:, None, :]
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    x = local[..., 0] * c - local[..., 1] * s + centres[:, None, 0]
    y = local[..., 0] * s + local[..., 1] * c + centres[:, None, 1]
    return np.stack([x, y], axis=-1)


def rectangle_edges(
    centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The 4K edges of K rotated rectangles as (4K, 2) starts and ends; edges 4k..4k+3 belong to box k."""
    corners = rectangle_corners(centres, angles, half_extents)
    return corners.reshape(-1, 2), corners[:, _NEXT_CORNER].reshape(-1, 2)


def point_rectangle_distances(
    points: np.ndarray, centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray
) -> np.ndarray:
    """(P, K) distance from each point to each rotated rectangle's boundary (0 inside)."""
    dx = points[:, None, 0] - centres[None, :, 0]
    dy = points[:, None, 1] - centres[None, :, 1]
    c, s = np.cos(angles)[None, :], np.sin(angles)[None, :]
    qx = np.abs(dx * c + dy * s) - half_extents[None, :, 0]  # into each box's own frame
    qy = np.abs(-dx * s + dy * c) - half_extents[None, :, 1]
    return np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))


def ray_segment_distances(
    origins: np.ndarray,
    directions: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    max_range: float | np.ndarray,
    skip: np.ndarray | None = None,
) -> np.ndarray:
    """Distance along each of M rays to the nearest of K segments it crosses, capped at ``max_range``.

    Vectorised over all (M, K) ray-segment pairs; ``skip`` is an optional (M, K)
    mask of pairs to ignore. A ray parallel to a segment never hits it.
    """
    if len(starts) == 0:
        return np.minimum(np.full(len(origins), np.inf), max_range)
    ex = (ends[:, 0] - starts[:, 0])[None, :]  # (1, K)
    ey = (ends[:, 1] - starts[:, 1])[None, :]
    dx, dy = directions[:, 0:1], directions[:, 1:2]  # (M, 1)
    wx = starts[None, :, 0] - origins[:, 0:1]  # (M, K)
    wy = starts[None, :, 1] - origins[:, 1:2]
    denom = dx * ey - dy * ex
    parallel = np.abs(denom) < 1e-12
    denom = np.where(parallel, 1.0, denom)
    t = (wx * ey - wy * ex) / denom
    u = (wx * dy - wy * dx) / denom
    miss = parallel | (t < 0.0) | (u < 0.0) | (u > 1.0)
    if skip is not None:
        miss |= skip
    t[miss] = np.inf
    return np.minimum(t.min(axis=1), max_range)


def line_of_sight(
    origins: np.ndarray,
    targets: np.ndarray,
    static_boxes: np.ndarray,
    starts: np.ndarray | None = None,
    ends: np.ndarray | None = None,
    skip: np.ndarray | None = None,
) -> np.ndarray:
    """(M,) True where the segment origin -> target crosses no static box and no segment.

    ``starts``/``ends`` are extra occluding segments (e.g. :func:`rectangle_edges`
    of movable boxes); ``skip`` (M, K) ignores some of them per pair (the target's own edges).
    """
    delta = targets - origins
    dist = np.hypot(delta[:, 0], delta[:, 1])
    safe = np.where(dist > 1e-12, dist, 1.0)[:, None]
    directions = np.where(dist[:, None] > 1e-12, delta / safe, np.array([1.0, 0.0]))
    blocked = ray_box_distances(origins, directions, static_boxes, np.inf)
    if starts is not None and len(starts):
        blocked = np.minimum(blocked, ray_segment_distances(origins, directions, starts, ends, np.inf, skip))
    return blocked >= dist - 1e-9


def in_cone(
    origins: np.ndarray, headings: np.ndarray, targets: np.ndarray, half_angle: float, max_range: float = math.inf
) -> np.ndarray:
    """(M,) True where each target lies within ``half_angle`` of its origin's heading and within range."""
    delta = targets - origins
    dist = np.hypot(delta[:, 0], delta[:, 1])
    forward = heading_vectors(headings)
    along = np.einsum("ij,ij->i", delta, forward)
    return ((along >= math.cos(half_angle) * dist) | (dist < 1e-12)) & (dist <= max_range)


def _slab_hits(boxes: np.ndarray, ox, oy, inv_x, inv_y) -> np.ndarray:
    """(M,) distance along each ray to the nearest axis-aligned box; arrays laid out (K, M) so reductions are fast.

    ``inv_x``, ``inv_y`` come from :func:`inverse_directions` (no exact zeros).
    """
    tx0 = (boxes[:, 0:1] - ox) * inv_x
    tx1 = (boxes[:, 2:3] - ox) * inv_x
    ty0 = (boxes[:, 1:2] - oy) * inv_y
    ty1 = (boxes[:, 3:4] - oy) * inv_y
    near = np.maximum(np.maximum(np.minimum(tx0, tx1), np.minimum(ty0, ty1)), 0.0)
    far = np.minimum(np.maximum(tx0, tx1), np.maximum(ty0, ty1))
    return np.where(far >= near, near, np.inf).min(axis=0)


def _segment_hits(sx, sy, ex, ey, ox, oy, dx, dy, mask=None) -> np.ndarray:
    """(M,) distance along each ray to the nearest of K segments ``s + u e``.

    (K, 1) segment and (M,) ray arrays broadcast to a (K, M) layout; parallel
    pairs miss; ``mask`` (K, M), where given, is False for pairs to ignore.
    """
    wx = sx - ox
    wy = sy - oy
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / (dx * ey - dy * ex)
        t = (wx * ey - wy * ex) * inv
        u = (wx * dy - wy * dx) * inv
    hit = (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    if mask is not None:
        hit &= mask
    return np.where(hit, t, np.inf).min(axis=0)


def _box_edge_columns(centres: np.ndarray, angles: np.ndarray, half_extents: np.ndarray):
    """Edges of rotated rectangles as four (4B, 1) columns: start x, start y, edge vector x, y.

    With a box's half axes u = hx (cos a, sin a) and v = hy (-sin a, cos a),
    corner k is ``c + su_k u + sv_k v`` (the :data:`_UNIT_CORNERS` signs) and
    edge k runs from corner k along +2u, +2v, -2u, -2v. For the few boxes of
    an env, plain Python floats beat numpy's per-call overhead on 8-element arrays.
    """
    if len(centres) > 8:
        c, s = np.cos(angles), np.sin(angles)
        hx, hy = half_extents[:, 0], half_extents[:, 1]
        ax = np.stack([c * hx, -s * hy], axis=1)  # x components of u and v
        ay = np.stack([s * hx, c * hy], axis=1)
        px = (ax @ _UNIT_CORNERS.T + centres[:, 0:1]).reshape(-1, 1)
        py = (ay @ _UNIT_CORNERS.T + centres[:, 1:2]).reshape(-1, 1)
        return px, py, (ax @ _EDGE_UV).reshape(-1, 1), (ay @ _EDGE_UV).reshape(-1, 1)
    rows = []
    for (cx, cy), a, (hx, hy) in zip(centres.tolist(), angles.tolist(), half_extents.tolist()):
        c, s = math.cos(a), math.sin(a)
        ux, uy, vx, vy = c * hx, s * hx, -s * hy, c * hy
        rows += (
            (cx - ux - vx, cy - uy - vy, 2 * ux, 2 * uy),
            (cx + ux - vx, cy + uy - vy, 2 * vx, 2 * vy),
            (cx + ux + vx, cy + uy + vy, -2 * ux, -2 * uy),
            (cx - ux + vx, cy - uy + vy, -2 * vx, -2 * vy),
        )
    edges = np.array(rows, dtype=np.float64).reshape(-1, 4)
    return edges[:, 0:1], edges[:, 1:2], edges[:, 2:3], edges[:, 3:4]


class Senses:
    """Everything agents with a heading perceive, cast in ONE numpy batch per call.

    Per agent: ``n_rays`` range-finder rays spread evenly around its heading
    (ray 0 straight ahead, then counter-clockwise on the page), stopped by
    static boxes, movable rotated boxes and other agents; and vision: agent i
    sees agent j (or box b) when the target's centre lies within
    ``half_angle`` of i's heading, within ``vision_range``, and the segment
    between the centres crosses no wall and no box (a box never hides its own
    centre; agents never block sight). All range rays and all sight lines go
    through the same two vectorised casts (slab test against the static
    boxes, ray-segment test against the movable boxes' edges), laid out
    (obstacles, rays) so numpy reduces along the fast axis; a call costs a
    few dozen numpy operations whatever the agent count.
    """

    def __init__(
        self,
        n_agents: int,
        n_boxes: int,
        n_rays: int,
        ray_range: float,
        half_angle: float,
        vision_range: float = math.inf,
    ):
        self.n_agents, self.n_boxes, self.n_rays = n_agents, n_boxes, n_rays
        self.ray_range, self.half_angle, self.vision_range = float(ray_range), float(half_angle), float(vision_range)
        n, b, r = n_agents, n_boxes, n_rays
        self._ray_offsets = np.tile(2.0 * np.pi * np.arange(r) / max(r, 1), n)  # (n*r,)
        self._ray_owner = np.repeat(np.arange(n), r)
        pairs = [(i, j) for i in range(n) for j in range(n) if i != j]
        self._pair_i = np.array([i for i, _ in pairs], dtype=np.int64)
        self._pair_j = np.array([j for _, j in pairs], dtype=np.int64)
        self._box_i = np.repeat(np.arange(n), b)
        self._box_b = np.tile(np.arange(b), n)
        self._owner = np.concatenate([self._ray_owner, self._pair_i, self._box_i])
        self._sight_owner = self._owner[n * r :]
        self._target = np.concatenate([self._pair_j, n + self._box_b])  # into [agents..., boxes...]
        self._next_edge = (np.arange(4 * b) // 4) * 4 + (np.arange(4 * b) + 1) % 4
        self._radii_cache = None
        self._n_pairs = len(pairs)
        rows = n * r + len(pairs) + n * b
        # (4B, rows): a sight line to box k is not stopped by box k's own edges (4k .. 4k+3).
        edge_box = np.repeat(np.arange(b), 4)
        self._may_block = np.ones((4 * b, rows), dtype=bool)
        self._may_block[:, n * r + len(pairs) :] = edge_box[:, None] != self._box_b[None, :]
        self._skip_own = self._ray_owner[None, :] == np.arange(n)[:, None]  # (n, n*r)
        self._cos_half = math.cos(self.half_angle)

    def sense(
        self,
        static_boxes: np.ndarray,
        positions: np.ndarray,
        radii: np.ndarray,
        headings: np.ndarray,
        box_centres: np.ndarray,
        box_angles: np.ndarray,
        box_half_extents: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns ``(rays (N, n_rays) distances, sees_agents (N, N) bool, sees_boxes (N, B) bool)``."""
        n, b, r = self.n_agents, self.n_boxes, self.n_rays
        nr = n * r
        # Rows: range rays, then sight lines to other agents, then to boxes; 1-D coordinate arrays.
        x = np.concatenate([positions[:, 0], box_centres[:, 0]])
        y = np.concatenate([positions[:, 1], box_centres[:, 1]])
        ox, oy = x[self._owner], y[self._owner]
        sx = x[self._target] - ox[nr:]
        sy = y[self._target] - oy[nr:]
        dist = np.hypot(sx, sy)
        scale = 1.0 / np.maximum(dist, 1e-12)  # a zero-length sight line gets direction (0, 0)
        sx *= scale
        sy *= scale
        angles = headings[self._ray_owner] + self._ray_offsets
        dx = np.concatenate([np.cos(angles), sx])
        dy = np.concatenate([np.sin(angles), sy])
        dy[:nr] *= -1.0  # angles turn from east towards north; y grows south
        inv_x = 1.0 / np.where(dx == 0.0, 1e-12, dx)
        inv_y = 1.0 / np.where(dy == 0.0, 1e-12, dy)
        hit = _slab_hits(static_boxes, ox, oy, inv_x, inv_y)
        if b:
            px, py, ex, ey = _box_edge_columns(box_centres, box_angles, box_half_extents)
            hit = np.minimum(hit, _segment_hits(px, py, ex, ey, ox, oy, dx, dy, self._may_block))
        rays = hit[:nr]
        if r:
            # Range-finder rays also stop at other agents: the first entry into a circle; the
            # ray's own agent is never hit (its origin is inside, so the entry lies behind).
            cx = positions[:, 0:1] - ox[:nr]  # (n, n*r)
            cy = positions[:, 1:2] - oy[:nr]
            along = cx * dx[:nr] + cy * dy[:nr]
            with np.errstate(invalid="ignore"):
                t = along - np.sqrt(along * along - cx * cx - cy * cy + self._radii_sq(radii))
            rays = np.minimum(rays, np.where(t >= 0.0, t, np.inf).min(axis=0))
            rays = np.minimum(rays, self.ray_range)
        # Vision: a clear line, within range, within the cone (a target at the eye counts as seen).
        dist_pairs = dist
        seen = hit[nr:] >= dist_pairs - 1e-9
        if self.vision_range < math.inf:
            seen &= dist_pairs <= self.vision_range
        h = headings[self._sight_owner]
        along = sx * np.cos(h) - sy * np.sin(h)
        seen &= (along >= self._cos_half) | (dist_pairs <= 1e-12)
        sees_agents = np.zeros((n, n), dtype=bool)
        sees_agents[self._pair_i, self._pair_j] = seen[: self._n_pairs]
        return rays.reshape(n, r), sees_agents, seen[self._n_pairs :].reshape(n, b)

    def _radii_sq(self, radii: np.ndarray) -> np.ndarray:
        if self._radii_cache is None or not np.array_equal(self._radii_cache[0], radii):
            self._radii_cache = (np.array(radii, dtype=np.float64), (np.asarray(radii, dtype=np.float64) ** 2)[:, None])
        return self._radii_cache[1]
