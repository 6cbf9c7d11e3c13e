"""Scripted reference players for hide-and-seek, written against the env's public state.

Five team policies, each built from the env it plays (``policy = ChasingSeekers(env)``:
they read ``agent_positions``, ``agent_headings``, ``box_positions``, ``box_angles``,
``box_half_extents``, ``box_locks``, ``holding``, ``plan``, ``room``, ``in_preparation`` and
``state()``, never private fields) and acting for the agents of their team that appear in the
observation dict:

- :class:`ChasingSeekers`: each seeker drives straight at the nearest hider and faces
  it; no path planning, so a wall between them stops it.
- :class:`RaidingSeekers`: each seeker follows the shortest path over the floor plan
  (through doors) to the nearest hider and faces it: it raids the room. The plan knows the
  walls only, so a box in its way stops it.
- :class:`RaidingAroundBoxes`: raiders that also go round the boxes as they stand (a finer
  grid: :mod:`policies.hide_and_seek.box_paths`), so only a shelter that closes the way in keeps them out.
- :class:`HidingHiders`: each hider walks into the hiders' room, to a cell as far from
  its doors as possible, and stays there facing a wall.
- :class:`FortBuildingHiders`: one hider per door grabs a plank by the middle of a long
  face, turns it along the door's wall, pushes it flat against the wall beside the door
  and, once the other hiders are in, slides it across the door and locks it (the moves and
  their physics: :mod:`policies.hide_and_seek.plank_handling`); the other hiders hide in the room. With
  the weld grab (``grab_joint="weld"``) the builder carries the plank instead, turning it
  with its own turns (:mod:`policies.hide_and_seek.plank_carrying`).

They are the yardsticks of the evaluation (``marl eval``: trained hiders against each
scripted seeker team and the other way round) and of the game itself: the ranking
fort > hiding > random against raiders is what makes forts worth learning. Each class
says which envs it serves (:meth:`applies_to`) and which team it plays (``team``).
"""

from __future__ import annotations

import math

import numpy as np

from marl.floorplan import cell_centre
from marl.geometry import point_rectangle_distances

from envs.hide_and_seek import forts
from envs.hide_and_seek.actions import IDLE
from policies.hide_and_seek import box_paths, plank_handling
from policies.hide_and_seek.plank_carrying import WeldCarrying

#: Distance (m) within which a waypoint counts as reached.
ARRIVED = 0.15


def heading_to(src, dst) -> float:
    """The heading (radians from east towards north on the page; y grows south) from ``src`` towards ``dst``."""
    return math.atan2(-(dst[1] - src[1]), dst[0] - src[0])


class _Team:
    """What every scripted team shares: its agents, path finding over the plan, and action building."""

    team = "hider"
    #: The lock component's "lock" value in every rule (1).
    LOCK = 1

    def __init__(self, env, seed: int = 0):
        self.env = env
        self._maps: dict = {}
        self._plan_rows = None
        self.rng = np.random.default_rng(seed)

    @classmethod
    def applies_to(cls, env) -> bool:
        return getattr(env, "metadata", {}).get("name", "").startswith("hide_and_seek")

    def _mine(self, observations) -> list[str]:
        return [a for a in observations if a.startswith(self.team)]

    def act(self, observations, deterministic: bool = True):
        env = self.env
        if self.team == "seeker" and env.in_preparation:
            # Frozen: the env idles a seeker's drive and tools in preparation whatever it asks, so
            # no plan is made (a raider's path searches were a seventh of its CPU there, for nothing).
            return {agent: IDLE.copy() for agent in self._mine(observations)}
        if self._plan_rows != env.plan.rows:
            self._maps, self._plan_rows = {}, env.plan.rows
        self._begin(observations)
        index = {a: i for i, a in enumerate(env.possible_agents)}
        actions = {}
        for agent in self._mine(observations):
            actions[agent] = self._action(agent, index[agent])
        return actions

    def _begin(self, observations) -> None:
        """Per-step bookkeeping before the agents act (override)."""

    def _action(self, agent: str, i: int) -> np.ndarray:
        raise NotImplementedError

    # --- helpers -----------------------------------------------------------------------

    def distance_map(self, cell) -> np.ndarray:
        if cell not in self._maps:
            self._maps[cell] = self.env.plan.distance_map([cell])
        return self._maps[cell]

    def waypoint(self, position, goal) -> tuple[float, float]:
        """Where to head next on the shortest 4-connected path over the plan from ``position`` to
        ``goal``. A point in a wall cell (with thin walls an agent can stand in one, against the
        wall) counts as in the free cell beside it on its side of the wall
        (:func:`policies.hide_and_seek.plank_handling.free_cell_near`): heading straight for a hider there
        would press on the wall for good."""
        plan, walls = self.env.plan, self.env.arena.static_boxes
        here, there = plank_handling.free_cell_near(plan, position, walls), plank_handling.free_cell_near(plan, goal, walls)
        if here is None or there is None or here == there:
            return tuple(goal)
        dist = self.distance_map(there)
        if dist[here] < 0:
            return tuple(goal)
        step, best = here, dist[here]
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            nxt = (here[0] + dr, here[1] + dc)
            if plan.is_free(nxt) and 0 <= dist[nxt] < best:
                step, best = nxt, dist[nxt]
        if step == there:
            return tuple(goal)
        # Keep to the centre line of the corridor: aim at the next cell's centre, and once
        # squarely in line with it, at the cell after (a smoother path round corners).
        return cell_centre(step)

    @staticmethod
    def drive(position, target, deadband: float = 0.08) -> tuple[int, int]:
        dx, dy = target[0] - position[0], target[1] - position[1]
        return (0 if dx < -deadband else 2 if dx > deadband else 1), (0 if dy < -deadband else 2 if dy > deadband else 1)

    def turn(self, i: int, heading: float) -> int:
        step = self.env.config.turn_step
        diff = plank_handling.wrap(heading - float(self.env.agent_headings[i]))
        return 2 if diff > 0.5 * step else 0 if diff < -0.5 * step else 1

    def action(self, i: int, move_to=None, face=None, grab: int = 0, lock: int = 0, deadband: float = 0.08) -> np.ndarray:
        position = self.env.agent_positions[i]
        dx, dy = self.drive(position, move_to, deadband) if move_to is not None else (1, 1)
        turn = self.turn(i, heading_to(position, face)) if face is not None else 1
        return np.array([dx, dy, turn, grab, lock], dtype=np.int64)

    def hiders(self) -> np.ndarray:
        return np.flatnonzero(self.env.is_hider)


class ChasingSeekers(_Team):
    """Seekers that drive straight at the nearest hider and face it (no path planning)."""

    team = "seeker"

    def _action(self, agent, i):
        positions = self.env.agent_positions
        hiders = self.hiders()
        target = positions[hiders[np.argmin(np.hypot(*(positions[hiders] - positions[i]).T))]]
        return self.action(i, move_to=target, face=target)


class RaidingSeekers(_Team):
    """Seekers that follow the plan's shortest path to the nearest hider, through doors, facing it."""

    team = "seeker"

    def _action(self, agent, i):
        positions = self.env.agent_positions
        hiders = self.hiders()
        target = positions[hiders[np.argmin(np.hypot(*(positions[hiders] - positions[i]).T))]]
        return self.action(i, move_to=self.waypoint(positions[i], target), face=target)


class RaidingAroundBoxes(RaidingSeekers):
    """Raiders that go round the boxes too: each seeker takes the shortest way, past walls and
    the boxes as they stand, to the nearest hider it can reach (:mod:`policies.hide_and_seek.box_paths`), and
    faces it. Where the boxes leave no way to any hider (a locked plank across the door) it
    raids as :class:`RaidingSeekers` do, pressing on the plank along the plan's path.

    The stricter yardstick for shelters: a plank in the way of a :class:`RaidingSeekers` raider
    stops it, since the plan knows no boxes (and a fort locked late still pays against it:
    the raider presses on the plank being slid across); against these only a shelter that
    closes every way in does."""

    def __init__(self, env, seed: int = 0):
        super().__init__(env, seed)
        self._paths_key, self._paths = None, None
        self._free = None

    def _begin(self, observations) -> None:
        env = self.env
        walls = env.arena.static_boxes
        key = (env.plan.rows, walls.tobytes())
        if key != self._paths_key:
            self._paths_key = key
            self._paths = box_paths.BoxPaths(env.plan.height, env.plan.width, walls, env.config.agent_radius)
        self._free = self._paths.free(env.box_positions, env.box_angles, env.box_half_extents)

    def _action(self, agent, i):
        positions, paths = self.env.agent_positions, self._paths
        distances, predecessors = paths.search(self._free, positions[i])
        touch = 2.0 * self.env.config.agent_radius
        hiders = self.hiders()
        best = None
        for h, cell, gap in zip(hiders, *paths.nearest_reachable_to(distances, positions[hiders])):
            if gap <= touch and (best is None or distances[cell] < distances[best[0]]):
                best = (int(cell), h)
        if best is None:
            return super()._action(agent, i)
        cell, h = best
        return self.action(i, move_to=paths.aim(predecessors, cell), face=positions[h])


class HidingHiders(_Team):
    """Hiders that walk into their room, each to its own cell far from the doors, and stay there."""

    def hide_cells(self) -> list[tuple[int, int]]:
        room = getattr(self.env, "room", None)
        plan = self.env.plan
        if room is None:  # no room: the free cells farthest from every seeker spawn cell
            cells = plan.free_cells
            return sorted(cells, key=lambda c: -(c[0] + c[1]))
        doors = [door.cell for door in room.doors]
        dist = plan.distance_map(doors)
        return sorted(room.cells, key=lambda c: (-int(dist[c]), c))

    def hide_target(self, i: int) -> tuple[float, float]:
        cells = self.hide_cells()
        rank = int(np.flatnonzero(self.hiders() == i)[0]) if i in self.hiders() else 0
        return cell_centre(cells[min(rank, len(cells) - 1)])

    def _action(self, agent, i):
        position = self.env.agent_positions[i]
        target = self.hide_target(i)
        return self.action(i, move_to=self.waypoint(position, target), face=(target[0] - 1.0, target[1] - 1.0), deadband=0.1)


class FortBuildingHiders(WeldCarrying, HidingHiders):
    """One hider per door pushes a plank flat across it and locks it once every hider is inside.

    The plan (:mod:`policies.hide_and_seek.plank_handling` gives the physics behind each move):

    1. *Jobs*, once per episode: for each door, the hider, plank and long face with the
       cheapest job (walk to that face + turn the plank + push it to the door); the other
       hiders walk into the room and hide at its far side. A job whose face gets blocked
       (planks knocked together) is chosen again.
    2. *Grip*: the builder walks round the plank (never through it) to the middle of the
       chosen face, faces the plank and grabs it there (other agents and planks are obstacles).
    3. *Carry*: the plank is turned about its centre (the builder walks round it) until its
       long side lies along the door's wall, pushed broadside at the wall and, flat on it,
       slid along it: to a parking spot beside the door while some hider is still outside
       (the door stays open for it), across the door once everyone is in.
    4. *Lock* as soon as the plank covers the door (the fort test of
       :mod:`envs.hide_and_seek.forts` on the plank's real pose); the push stops that step,
       so the plank is not sunk in the wall when the lock needs it clear.

    Every step starts again from the public state (positions, angles, velocities from
    ``state()``), so a knock or a slip is corrected, not compounded.

    With ``env.config.grab_joint == "weld"`` steps 2-4 are :class:`policies.hide_and_seek.plank_carrying.WeldCarrying`'s:
    in through the door along its axis, grip as above, then turn the held plank by whole turn
    steps (it swings about the builder, so the way round that clears the walls is chosen, or the
    plank is first carried where it can swing), carry it to the parking spot or across the door,
    and lock. Against the raiders from anywhere starts: 0.97 hidden (held-out seeds 3000-3199),
    against 0.87 with the pivot grab.
    """

    #: Distance (m) inside the door's wall face a hider must be before the door is closed on it.
    INSIDE = 0.9
    #: How far (m) from the middle of a face the builder may take hold (a push stays straight).
    GRIP_ALONG = 0.15
    #: Turn error (rad) above which the builder turns the plank before pushing it (measured
    #: best of 0.25 - 0.75: the wall flattens what is left).
    TURN_FIRST = 0.6
    #: Braking while turning: brake when the error left is under this many times the last
    #: step's turn (plus 0.1 rad), so the swing does not overshoot.
    TURN_BRAKE = 1.2
    #: A plank still AIM_DEPTH (m) off the wall that must also move more than AIM_ALONG (m)
    #: along it is first turned so that the slanted (45 degree) push runs through its centre;
    #: pushed slanted as it lies, it would slew (seeds 1000-1099: 0.90 hidden with this, 0.85
    #: without; held-out seeds 2000-2099: 0.86 and 0.84).
    AIM_DEPTH, AIM_ALONG = 1.0, 0.7

    def __init__(self, env, seed: int = 0):
        super().__init__(env, seed)
        self._last_step = None
        self.jobs: dict = {}

    # --- per episode and per step ------------------------------------------------------

    def _begin(self, observations) -> None:
        env = self.env
        step = env.step_count
        if self._last_step is None or step < self._last_step or self._plan_key != env.plan.rows:
            self._new_episode()
        self._velocity = plank_handling.agent_velocities(env)
        self._last_step = step

    def _new_episode(self) -> None:
        env = self.env
        self._plan_key = env.plan.rows
        self.navigator = plank_handling.Navigator(env.plan, env.arena.static_boxes, float(env.arena.radii[0]) + 0.03)
        self.jobs = self._assign_jobs()

    def _assign_jobs(self) -> dict:
        """hider index -> job (door, box, side, its poses, parking spot), cheapest first, one hider and plank per door."""
        env, room = self.env, getattr(self.env, "room", None)
        if room is None or not env.config.n_boxes:
            return {}
        jobs, hiders, boxes = {}, list(self.hiders()), list(range(len(env.box_positions)))
        for door in room.doors:
            poses = plank_handling.door_poses(door, env.config.wall_thickness, env.config.box_dimensions)
            options = [(self._job_cost(h, b, side, poses), int(h), b, side) for h in hiders for b in boxes for side in (1, -1)]
            if not options:
                break
            _, hider, box, side = min(options)
            jobs[hider] = {"door": door, "box": box, "side": side, "poses": poses, "stage": self._stage(poses, box)}
            hiders.remove(hider)
            boxes.remove(box)
        return jobs

    def _stage(self, poses: dict, box: int) -> np.ndarray:
        """Where the plank is parked while the door stays open: flat on the wall, one plank length
        beside the door, on the side it is nearer now."""
        centre = self.env.box_positions[box]
        return min(poses["stages"], key=lambda stage: float(np.hypot(*(stage - centre))))

    def _job_cost(self, hider: int, box: int, side: int, poses: dict) -> float:
        """Metres of walking the job takes: to the face, round the turn, and the push to the door
        (inf when the face is against a wall or another plank: nowhere to stand)."""
        env = self.env
        centre, angle, half = env.box_positions[box], float(env.box_angles[box]), env.box_half_extents[box]
        radius = float(env.arena.radii[hider])
        grip = plank_handling.face_point(centre, angle, half, side, radius + plank_handling.GRIP_GAP)
        others = [k for k in range(len(env.box_positions)) if k != box]
        planks = (env.box_positions[others], env.box_angles[others], env.box_half_extents[others])
        crowded = others and point_rectangle_distances(grip[None], *planks).min() < radius
        if crowded or plank_handling.clearance(grip, env.arena.static_boxes)[0] < radius or not env.room.contains(grip)[0]:
            return math.inf
        walk = self.navigator.length(env.agent_positions[hider], grip)
        turn = abs(plank_handling.wrap(plank_handling.goal_angle(plank_handling.to_local(grip, centre, angle), poses["normal"]) - angle))
        return walk + 0.8 * turn + float(np.hypot(*(poses["cover"] - centre)))

    def _others_inside(self, builder: int, poses: dict) -> bool:
        """True when every other hider stands in the room, :attr:`INSIDE` past the door's wall face."""
        env = self.env
        positions = env.agent_positions
        for h in self.hiders():
            if h != builder:
                depth = float((positions[h] - poses["mid"]) @ poses["normal"])
                if depth < self.INSIDE or not env.room.contains(positions[h])[0]:
                    return False
        return True

    # --- acting ------------------------------------------------------------------------

    def _action(self, agent, i):
        job = self.jobs.get(i)
        if job is None:
            return self._hide(i)
        env = self.env
        box = job["box"]
        centre = env.box_positions[box]
        if env.box_locks[box] == "hider":  # done: stay by it, facing it
            return self.action(i, face=centre)
        held = env.holding[agent]
        if held == box:
            return self._carry_welded(i, job) if env.config.grab_joint == "weld" else self._carry(i, job)
        job.pop("weld", None)  # a weld's bookkeeping lasts as long as its grab
        if held >= 0:  # took the wrong plank: let go
            return self.action(i, face=centre)
        if math.isinf(self._job_cost(i, box, job["side"], job["poses"])):
            self.jobs = self._assign_jobs()  # its face got blocked: choose again
            if i not in self.jobs:
                return self._hide(i)
            job = self.jobs[i]
        return self._grip_welded(i, job) if env.config.grab_joint == "weld" else self._grip(i, job)

    def _along(self, job: dict, point) -> float:
        """How far ``point`` lies along the door's wall from the door's middle."""
        return float((np.asarray(point) - job["poses"]["mid"]) @ job["poses"]["along"])

    def _hide(self, i: int) -> np.ndarray:
        """A hider with no plank to move walks to the room's far side, away from the builders' parking spots."""
        env = self.env
        if getattr(env, "room", None) is None:  # no room (the 'rooms' layout): hide as HidingHiders do
            return super()._action(None, i)
        position = env.agent_positions[i]
        stages = [job["stage"] for job in self.jobs.values()]
        cells = self.hide_cells()
        far = [c for c in cells if self.distance_map(cells[0])[c] <= 2] or cells
        target = np.array(cell_centre(max(far, key=lambda c: min((float(np.hypot(*(np.array(cell_centre(c)) - s))) for s in stages), default=0.0))))
        goal = self.navigator.waypoint(position, target)
        walls, radius = env.arena.static_boxes, float(env.arena.radii[i])
        boxes = (env.box_positions, env.box_angles, env.box_half_extents)
        inside = bool(env.room.contains(position)[0])  # outside, walk through planks (one may block the door)

        def cost(q) -> float:
            planks = inside and len(boxes[0]) and point_rectangle_distances(np.asarray(q)[None], *boxes).min() < radius + 0.05
            blocked = plank_handling.clearance(q, walls)[0] < radius - 0.03 or planks
            return float(np.hypot(*(q - goal))) + (3.0 if blocked else 0.0)

        return self._move(i, self._best_move(i, cost), target)

    def _best_move(self, i: int, cost) -> tuple[int, int]:
        """The drive command (x, y) whose predicted next position costs least (braking wins ties)."""
        env = self.env
        position, velocity = env.agent_positions[i], self._velocity[i]
        speed, seconds = env.config.max_speed, env.config.step_seconds
        others = np.delete(env.agent_positions, i, axis=0)
        near = 2.0 * float(env.arena.radii[i]) + 0.05

        def total(move) -> float:
            q = plank_handling.predicted(position, velocity, move, speed, seconds)
            crowded = len(others) and float(np.hypot(*(others - q).T).min()) < near  # other agents are obstacles
            return cost(q) + (3.0 if crowded else 0.0) + (0.0 if move == (1, 1) else 0.01)

        scored = [(total(m), k) for k, m in enumerate(plank_handling.MOVES)]
        return plank_handling.MOVES[min(scored)[1]]

    def _move(self, i: int, move, face, grab: int = 0, lock: int = 0) -> np.ndarray:
        turn = self.turn(i, heading_to(self.env.agent_positions[i], face))
        return np.array([move[0], move[1], turn, grab, lock], dtype=np.int64)

    def _grip(self, i: int, job: dict) -> np.ndarray:
        """Walk round the plank to the middle of the job's face (never through the plank); grab
        once the face is within reach and the plank in sight."""
        env = self.env
        box, side = job["box"], job["side"]
        position = env.agent_positions[i]
        centre, angle, half = env.box_positions[box], float(env.box_angles[box]), env.box_half_extents[box]
        radius, reach = float(env.arena.radii[i]), env.config.grab_reach
        along, out = plank_handling.to_local(position, centre, angle) * np.array([1.0, side])
        gap = out - half[1] - radius
        if env.sees_boxes[i, box] and -0.02 <= gap <= reach - 0.05 and abs(along) <= self.GRIP_ALONG:
            return self._move(i, (1, 1), centre, grab=1)
        walls = env.arena.static_boxes
        plank = (centre[None], np.array([angle]), half[None])

        outside = not env.room.contains(position)[0]  # outside, walk through it (it may block the door)

        def blocked(point) -> float:  # walls, and the plank's body (not its face: touching that is fine)
            wall = 10.0 if plank_handling.clearance(point, walls)[0] < radius - 0.03 else 0.0
            if outside:
                return wall
            a, o = plank_handling.to_local(point, centre, angle) * np.array([1.0, side])
            inside = float(point_rectangle_distances(np.asarray(point)[None], *plank)[0, 0]) < radius - 0.02
            return wall + (10.0 if inside and (o < half[1] or abs(a) > half[0]) else 0.0)

        if float(np.hypot(*(centre - position))) > 2.0:  # far: head for the face by the plan
            goal = self.navigator.waypoint(position, plank_handling.face_point(centre, angle, half, side, radius + 0.1))
            return self._move(i, self._best_move(i, lambda q: float(np.hypot(*(q - goal))) + blocked(q)), centre)
        if out < half[1] + radius - 0.1:  # level with the plank or behind it: round the nearer end
            end = 1.0 if along >= 0 else -1.0
            corner = centre + plank_handling.rotation(angle) @ np.array([end * (half[0] + radius + 0.2), side * (half[1] + radius + 0.2)])
            goal = self.navigator.waypoint(position, corner)
            return self._move(i, self._best_move(i, lambda q: float(np.hypot(*(q - goal))) + blocked(q)), centre)

        def to_face(q) -> float:
            a, o = plank_handling.to_local(q, centre, angle) * np.array([1.0, side])
            g = o - half[1] - radius
            return max(abs(a) - 0.5 * self.GRIP_ALONG, 0.0) + max(g - 0.5 * reach, 0.0) + 0.5 * max(-g, 0.0) + blocked(q)

        return self._move(i, self._best_move(i, to_face), centre)

    def _carry(self, i: int, job: dict) -> np.ndarray:
        """Turn the held plank along the wall, push it flat against the wall and slide it to the
        parking spot, or across the door once every other hider is in; lock it as soon as it covers the door."""
        env = self.env
        box, door, poses = job["box"], job["door"], job["poses"]
        centre, half = env.box_positions[box], env.box_half_extents
        covered = forts.door_covered(door, env.config.wall_thickness, centre[None], env.box_angles[box : box + 1], half[box : box + 1], env.arena.static_boxes)
        if covered:  # lock it where it lies; no push this step, so it is not sunk in the wall
            return self._move(i, (1, 1), centre, grab=1, lock=self.LOCK)
        normal, along = poses["normal"], poses["along"]
        goal = poses["cover"] if self._others_inside(i, poses) else job["stage"]
        slide = self._slide(float((goal - centre) @ along), float(self._velocity[i] @ along))
        depth = float((centre - poses["mid"]) @ normal) - 0.5 * env.config.box_dimensions[1]
        press = 0.0 if depth < 0.02 and slide else 1.0  # flat on the wall: slide without pressing
        command = -normal * press + slide * along
        aim = None  # the angle to turn it to first: along the wall, or (far off it) in line with a slanted push
        if press and slide and depth > self.AIM_DEPTH and abs(float((goal - centre) @ along)) > self.AIM_ALONG:
            grip = plank_handling.to_local(env.agent_positions[i], centre, float(env.box_angles[box]))
            aim = plank_handling.wrap(math.atan2(command[1], command[0]) - math.atan2(-grip[1], -grip[0]))
        turn = self._turn(i, job, aim)
        if turn is not None:
            return turn
        return self._move(i, tuple(1 + int(np.sign(round(float(c), 6))) for c in command), centre, grab=1)

    def _turn(self, i: int, job: dict, aim: float | None = None):
        """One step of turning the held plank until its long side lies along the wall (or to the
        angle ``aim``), walking round its centre, braking as it swings near, moving it towards
        open floor if it jams; None once it is within :attr:`TURN_FIRST` (pushing it flat on
        the wall does the rest)."""
        env = self.env
        box = job["box"]
        position, centre, angle = env.agent_positions[i], env.box_positions[box], float(env.box_angles[box])
        goal_angle = plank_handling.goal_angle(plank_handling.to_local(position, centre, angle), job["poses"]["normal"]) if aim is None else aim
        turning = plank_handling.wrap(angle - job.get("angle_before", angle))  # radians in the last step
        job["angle_before"] = angle
        error = plank_handling.wrap(goal_angle - angle)
        if abs(error) <= self.TURN_FIRST:
            job["turning"] = False
            return None
        if turning * error > 0 and abs(error) < self.TURN_BRAKE * abs(turning) + 0.1:
            return self._move(i, (1, 1), centre, grab=1)
        tangent = plank_handling.rotation(math.copysign(0.5 * math.pi, error)) @ (position - centre)
        tangent = tangent / max(float(np.hypot(*tangent)), 1e-9)
        if abs(turning) < 0.03 and job.get("turning"):  # it did not turn: jammed
            tangent = tangent + 0.8 * self._away(box)
        job["turning"] = True
        return self._move(i, plank_handling.closest_move(tangent), centre, grab=1)

    @staticmethod
    def _slide(error: float, speed: float) -> float:
        """-1, 0 or +1 along the wall: drive towards ``error``; brake when near, or when coasting there."""
        if abs(error) < 0.05 or (speed * error > 0 and abs(error) < 0.04 + 0.1 * abs(speed)):
            return 0.0
        return float(np.sign(error))

    def _away(self, box: int) -> np.ndarray:
        """Unit vector from the plank towards the middle of the room (open floor to turn it on)."""
        centre = self.env.box_positions[box]
        away = np.mean([cell_centre(c) for c in self.env.room.cells], axis=0) - centre
        return away / max(float(np.hypot(*away)), 1e-9)
