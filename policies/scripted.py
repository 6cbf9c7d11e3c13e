"""Scripted reference players for hide-and-seek, written against the env's public state.

Four team policies, each built from the env it plays (``policy = ChasingSeekers(env)``:
they read ``agent_positions``, ``agent_headings``, ``box_positions``, ``box_angles``,
``box_locks``, ``holding``, ``plan``, ``room`` and ``in_preparation``, never private
fields) and acting for the agents of their team that appear in the observation dict:

- :class:`ChasingSeekers`: each seeker drives straight at the nearest hider and faces
  it; no path planning, so a wall between them stops it.
- :class:`RaidingSeekers`: each seeker follows the shortest path over the floor plan
  (through doors) to the nearest hider and faces it: it raids the room.
- :class:`HidingHiders`: each hider walks into the hiders' room, to a cell as far from
  its doors as possible, and stays there facing a wall.
- :class:`FortBuildingHiders`: one hider per door tows a box (grabbed at one end, so it
  trails aligned behind) along the wall until it lies across the door, lets go, turns to
  it and locks it; the other hiders hide in the room.

They are the yardsticks of the evaluation (``marl eval``: trained hiders against each
scripted seeker team and the other way round) and of the game itself: the ranking
fort > hiding > random against raiders is what makes forts worth learning. Each class
says which envs it serves (:meth:`applies_to`) and which team it plays (``team``).
"""

from __future__ import annotations

import math

import numpy as np

from marl.floorplan import cell_centre, cell_of

from envs.hide_and_seek import forts

#: Distance (m) within which a waypoint counts as reached.
ARRIVED = 0.15


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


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
        """Where to head next on the shortest 4-connected path over the plan from ``position`` to ``goal``."""
        plan = self.env.plan
        here, there = cell_of(*position), cell_of(*goal)
        if here == there or not plan.is_free(here) or not plan.is_free(there):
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
        diff = _wrap(heading - float(self.env.agent_headings[i]))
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


class FortBuildingHiders(HidingHiders):
    """One hider per door tows a box across it, lets go and locks it; the others hide (see the module docstring)."""

    #: Gap (m) kept between the agent's surface and the box end it tows by.
    TOW_GAP = 0.05

    def __init__(self, env, seed: int = 0):
        super().__init__(env, seed)
        self._episode = None

    def _begin(self, observations) -> None:
        env = self.env
        key = (id(env.arena), env.plan.rows)
        if key != self._episode:  # a new episode: assign builders and boxes
            self._episode = key
            room = getattr(env, "room", None)
            self.jobs = {}  # hider index -> (door, box)
            if room is not None and env.config.n_boxes:
                positions, boxes = env.agent_positions, env.box_positions
                free_hiders, free_boxes = list(self.hiders()), list(range(len(boxes)))
                for door in room.doors:
                    if not free_hiders or not free_boxes:
                        break
                    a, b, _ = door.opening(env.config.wall_thickness)
                    mid = 0.5 * (a + b)
                    box = min(free_boxes, key=lambda k: float(np.hypot(*(boxes[k] - mid))))
                    hider = min(free_hiders, key=lambda h: float(np.hypot(*(positions[h] - boxes[box]))))
                    self.jobs[int(hider)] = (door, box, {"stage": "fetch"})
                    free_hiders.remove(hider)
                    free_boxes.remove(box)

    def _action(self, agent, i):
        if i not in self.jobs:
            return super()._action(agent, i)
        door, box, state = self.jobs[i]
        env = self.env
        position = env.agent_positions[i]
        centre = env.box_positions[box]
        locks = env.box_locks
        if locks[box] == "hider":
            state["stage"] = "done"
        if state["stage"] == "done":
            return self.action(i, face=centre)
        a, b, normal = door.opening(env.config.wall_thickness)
        along = (b - a) / np.linalg.norm(b - a)
        mid = 0.5 * (a + b)
        length = max(env.box_half_extents[box]) * 2.0
        radius = float(env.arena.radii[i])
        # The towing line runs along the wall, one agent radius (+ a little) in from its face.
        lane = mid + normal * (radius + 0.01)
        tow = 0.5 * length + radius + self.TOW_GAP
        # Tow from the side of the door the box is on: finish with the box centred on the door.
        side = 1.0 if float(np.dot(centre - mid, along)) >= 0 else -1.0
        finish = lane - along * side * tow  # the agent ends past the door, the box trails across it
        start = lane + along * side * (tow + 0.3)
        holding = env.holding[agent] == box
        covered = forts.door_covered(door, env.config.wall_thickness, centre[None], env.box_angles[box : box + 1], env.box_half_extents[box : box + 1], env.arena.static_boxes)
        if covered and state["stage"] != "release":
            state["stage"] = "release"  # the box lies across the door (towed there, or it started there)
        if state["stage"] == "fetch":
            if holding:
                state["stage"] = "to_start"
            else:
                angle = float(env.box_angles[box])
                axis = np.array([math.cos(angle), math.sin(angle)])
                if float(np.dot(axis, position - centre)) < 0:  # the box end nearer the agent
                    axis = -axis
                end = centre + axis * (0.5 * length + radius + self.TOW_GAP)
                beyond = centre + axis * (0.5 * length + radius + 0.5)
                lateral = abs(float(np.dot(position - centre, np.array([-axis[1], axis[0]]))))
                in_line = float(np.dot(position - centre, axis)) > 0.5 * length + radius and lateral < 0.35
                if in_line:  # grab as soon as the end is in reach (the env takes the nearest box seen)
                    return self.action(i, move_to=end, face=centre, grab=1, deadband=0.15)
                return self.action(i, move_to=self.waypoint(position, beyond), face=centre, deadband=0.15)
        if not holding and state["stage"] in ("to_start", "tow"):
            state["stage"] = "fetch"
            return self.action(i, face=centre)
        if state["stage"] == "to_start":
            if np.hypot(*(start - position)) < 0.3:
                state["stage"] = "tow"
            return self.action(i, move_to=self.waypoint(position, start), face=centre, grab=1, deadband=0.15)
        if state["stage"] == "tow":
            # One env step at full speed covers 0.5 m: drive along the wall, correct sideways
            # only when well off the lane, and stop within a quarter metre of the finish.
            # Near the finish it moves in pulses (a step of drive from rest goes about 0.13 m, then a
            # step of brake) until the box covers the door (checked above) or the finish is reached.
            error = finish - position
            along_error, lane_error = float(error @ along), float(error @ normal)
            if abs(along_error) < 0.08:
                state["stage"] = "release"
                return self.action(i, face=centre, grab=0)
            state["pulse"] = not state.get("pulse", False)
            if abs(along_error) < 0.6 and not state["pulse"]:
                return np.array([1, 1, self.turn(i, heading_to(position, centre)), 1, 0], dtype=np.int64)
            command = along * np.sign(along_error) + (normal * np.sign(lane_error) if abs(lane_error) > 0.15 else 0.0)
            dx, dy = (1 + int(np.sign(round(float(c), 6))) for c in command)
            return np.array([dx, dy, self.turn(i, heading_to(position, centre)), 1, 0], dtype=np.int64)
        # release: let go, step up to the middle of the box's room side and press it flat
        # against the wall (in pulses); lock it once it covers the door, or as preparation ends.
        width = 2.0 * float(min(env.box_half_extents[box]))
        if not covered and abs(float((centre - mid) @ along)) > 0.15 and not holding:
            state.update(stage="fetch", pressing=False)  # it came to rest off the door: tow it again
            return self.action(i, face=centre)
        front = centre + normal * (0.5 * width + radius + 0.02)
        late = env.step_count >= env.prep_steps - 2
        lock = self.LOCK if covered or late else 0
        if np.hypot(*(front - position)) > 0.3 and not state.get("pressing"):
            return self.action(i, move_to=self.waypoint(position, front), face=centre, grab=0, lock=lock)
        state["pressing"] = True
        state["pulse"] = not state.get("pulse", False)
        if not state["pulse"] or covered:
            return self.action(i, face=centre, grab=0, lock=lock)
        dx, dy = (1 + int(np.sign(round(float(c), 6))) for c in -normal)
        return np.array([dx, dy, self.turn(i, heading_to(position, centre)), 0, lock], dtype=np.int64)
