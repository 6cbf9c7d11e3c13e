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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from marl.floorplan import FloorPlan

#: Pymunk collision types.
WALL_TYPE = 1
AGENT_TYPE = 2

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
        """(n_agents, n_rays) distances to the nearest static box and to the nearest other agent."""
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
