"""How a scripted hider carries a plank across a door with a weld grab (``grab_joint="weld"``).

With the weld (:mod:`envs.hide_and_seek.tools`) a held plank keeps its angle to its
holder's heading: it travels with the holder as one rigid piece, and each turn action
swings it by ``turn_step`` about the holder's centre (lagging a step or two: the weld's
torque is capped). That makes the fort a matter of bookkeeping rather than of friction
(compare :mod:`policies.hide_and_seek.plank_handling`, the pivot grab's moves). The moves of
:class:`WeldCarrying`, for :class:`policies.hide_and_seek.scripted.FortBuildingHiders`:

- **enter**: a builder outside the room walks to the door by the plan and then straight in
  along the door's axis, pushing in a plank that lies in the doorway (it would otherwise
  shut its own builder out); one that gets nowhere for a few steps (another plank in the
  way, the other hider face to face in the doorway) steps aside;
- **grip**: as with the pivot, the middle of a long face, the plank in sight;
- **turn**: whole turn steps until the plank lies along the door's wall with the builder on
  the room side. A heading changes by whole steps, so the angle the weld holds is known
  exactly (:func:`held_angle`) and planks spawn axis-aligned: the goal angle is reached,
  not approached. The plank swings about the builder, so the way round whose sweep stays
  clear of walls and the other planks is taken; with neither clear, the builder first
  carries the plank to the nearest spot where one is;
- **carry**: the plank's centre is driven to the parking spot beside the door (while some
  hider is still outside: the door stays open for it) or the covering pose across it,
  with a braking controller on each axis (along the wall, and towards it) on the shared
  velocity. A plank held off the weld's angle for a few steps (knocked, or pressed flat on
  a wall) is let go and taken again, so the weld holds the angle it has;
- **lock** once the plank covers the door (the fort test of :mod:`envs.hide_and_seek.forts`)
  and every other hider is in, with no push that step; the lock releases the grab.

Every step reads the public state again (positions, headings, angles, velocities).
"""

from __future__ import annotations

import math

import numpy as np

from marl.floorplan import cell_centre
from marl.geometry import point_rectangle_distances

from envs.hide_and_seek import forts
from policies.hide_and_seek import plank_handling
from policies.hide_and_seek.plank_handling import rotation, wrap

#: Local points (units of the half extents) on a plank's outline that the sweep test checks.
_OUTLINE = np.array(
    [(x, y) for x in np.linspace(-1.0, 1.0, 7) for y in (-1.0, 1.0)] + [(x, y) for x in (-1.0, 1.0) for y in (-0.5, 0.0, 0.5)]
)


def held_angle(grip: dict, heading: float) -> float:
    """The box angle (Pymunk's, clockwise on the page) a weld taken at ``grip`` (the holder's heading and
    the box's angle then) holds at ``heading``: a heading grows counter-clockwise, so the box turns back."""
    return grip["angle"] - (heading - grip["heading"])


def outline(centre, angle: float, half_extents) -> np.ndarray:
    """(P, 2) points on the outline of a box at ``centre`` turned by ``angle``."""
    return np.asarray(centre) + (_OUTLINE * np.asarray(half_extents)) @ rotation(angle).T


class WeldCarrying:
    """The weld moves of :class:`policies.hide_and_seek.scripted.FortBuildingHiders` (see the module docstring).

    A mixin: it uses the builder's ``env``, ``_others_inside``, ``_slide``, ``_best_move`` and
    ``jobs``; each job keeps its weld's bookkeeping under ``"weld"`` (dropped when the grab is)."""

    #: Steps without progress after which a builder on its way to the plank steps aside.
    STUCK_STEPS = 4
    #: Angle error (rad) within which a held plank counts as turned.
    ALIGNED = 0.06
    #: Gap (m) a swinging plank must keep from walls and other planks.
    SWEEP_GAP = 0.03
    #: Depth (m) off the wall face above which the plank is pushed at the wall.
    FLAT = 0.015
    #: Steps a builder pushes a skewed plank flat on the wall with its body, the grab let go.
    FLATTEN_STEPS = 2
    #: Steps a plank may lie off the weld's angle (knocked, or flattened on the wall) before it is taken again.
    SLIP_STEPS = 3

    def _grip_welded(self, i: int, job: dict) -> np.ndarray:
        """Walk to the plank's face and grab it (the builder's grip); from outside the room, first
        in through the door, pushing in a plank that lies in the doorway (a plank just inside it
        would otherwise shut its builder out). A builder that has not got anywhere in
        :attr:`STUCK_STEPS` steps (against another plank, or face to face with the other hider in
        the doorway) steps aside for two steps, to one side and the next time to the other (a rule
        of the episode alone, so an episode plays the same whatever was played before it)."""
        env = self.env
        position = env.agent_positions[i]
        centre = env.box_positions[job["box"]]
        track = job.setdefault("track", [])
        track.append(position.copy())
        del track[: -self.STUCK_STEPS - 1]
        if self._lockable_now(i, job):  # it covers the door as it lies (pushed flat, say): lock it
            return self._move(i, (1, 1), centre, lock=self.LOCK)
        if job.get("flatten"):  # just let go of a skewed plank on the wall: push it flat
            job["flatten"] -= 1
            return self._move(i, plank_handling.closest_move(-job["poses"]["normal"]), centre)
        if job.get("dodge"):
            job["dodge"] -= 1
            return self._move(i, job["dodge_move"], centre)
        action = self._grip(i, job) if env.room.contains(position)[0] else self._enter(i, job["poses"], centre)
        moving = action[3] == 0 and (action[0] != 1 or action[1] != 1)
        if moving and len(track) > self.STUCK_STEPS and float(np.hypot(*(track[-1] - track[0]))) < 0.1:
            heading = action[:2].astype(np.float64) - 1.0
            job["dodges"] = job.get("dodges", 0) + 1  # to the left first, then each time the other side
            aside = rotation(0.5 * math.pi if job["dodges"] % 2 else -0.5 * math.pi) @ heading
            job["dodge"], job["dodge_move"] = 1, plank_handling.closest_move(aside)
            track.clear()
            return self._move(i, job["dodge_move"], centre)
        return action

    def _lockable_now(self, i: int, job: dict) -> bool:
        """True when agent ``i``, not holding its plank, may lock it where it lies: it covers the door,
        every other hider is in, and it is the nearest plank in reach and sight (the one a lock takes)."""
        env, box = self.env, job["box"]
        if not env.sees_boxes[i, box] or not self._others_inside(i, job["poses"]):
            return False
        gaps = point_rectangle_distances(env.agent_positions[i][None], env.box_positions, env.box_angles, env.box_half_extents)[0]
        gaps = gaps - float(env.arena.radii[i])
        seen = np.flatnonzero(env.sees_boxes[i])
        if gaps[box] > env.config.grab_reach - 0.02 or int(seen[np.argmin(gaps[seen])]) != box:
            return False
        centre, angle, half = env.box_positions[box], env.box_angles[box : box + 1], env.box_half_extents[box : box + 1]
        return forts.door_covered(job["door"], env.config.wall_thickness, centre[None], angle, half, env.arena.static_boxes)

    def _enter(self, i: int, poses: dict, face) -> np.ndarray:
        """From outside the room: by the plan (walls the only obstacles) to the door, then straight in."""
        env = self.env
        position = env.agent_positions[i]
        inside = poses["mid"] + poses["normal"] * self.INSIDE
        offset = float((position - poses["mid"]) @ poses["along"])
        if float(np.hypot(*(position - poses["mid"]))) > 1.0 or abs(offset) > 0.3:
            goal = self.navigator.waypoint(position, inside)
            walls, radius = env.arena.static_boxes, float(env.arena.radii[i])
            move = self._best_move(i, lambda q: float(np.hypot(*(q - goal))) + (10.0 if plank_handling.clearance(q, walls)[0] < radius - 0.03 else 0.0))
            return self._move(i, move, face)
        return self._move(i, plank_handling.closest_move(inside - position), face)

    def _carry_welded(self, i: int, job: dict) -> np.ndarray:
        """One step with the plank held: lock it if it covers the door and everyone is in, else
        turn it (by the held angle, not the lagging real one), wait for it to swing home, or carry it."""
        env = self.env
        box, poses = job["box"], job["poses"]
        position, heading = env.agent_positions[i], float(env.agent_headings[i])
        centre, angle, half = env.box_positions[box], float(env.box_angles[box]), env.box_half_extents[box]
        job.pop("track", None)
        weld = job.get("weld")
        if weld is None:  # just taken: the weld holds the plank at this angle to this heading
            weld = job["weld"] = {"heading": heading, "angle": angle, "slip": 0, "way": 0}
        covered = forts.door_covered(job["door"], env.config.wall_thickness, centre[None], np.array([angle]), half[None], env.arena.static_boxes)
        if covered and self._others_inside(i, poses):  # lock it where it lies; no push and no turn this step
            return self._welded_action(1, 1, lock=self.LOCK)
        goal = plank_handling.goal_angle(plank_handling.to_local(position, centre, angle), poses["normal"])
        held = held_angle(weld, heading)
        remaining = self._turn_left(weld, wrap(goal - held))
        if abs(remaining) > 0.5 * env.config.turn_step:
            way = int(np.sign(remaining))
            if weld["way"] == 0:  # choose the way round once: the one whose sweep is clear
                options = (remaining, remaining - way * 2.0 * math.pi)
                for option in options:
                    if self._sweep_clear(i, box, option):
                        weld["way"] = int(np.sign(option))
                        break
                else:
                    return self._to_turn_spot(i, box, options, job)
            remaining = self._turn_left(weld, wrap(goal - held))
            if abs(remaining) > 0.5 * env.config.turn_step:  # the box turns by minus the heading's turn
                return self._welded_action(1, 1, turn=1 - int(np.sign(remaining)))
        weld["way"] = 0
        if abs(wrap(angle - held)) > self.ALIGNED:  # the plank lags the weld, or something holds it off
            weld["slip"] += 1
            if weld["slip"] > self.SLIP_STEPS:
                return self._welded_action(1, 1, grab=0)  # let go; it is taken again at the angle it has
            return self._welded_action(1, 1)  # wait for it to swing home
        weld["slip"] = 0
        if abs(wrap(goal - angle)) > self.ALIGNED and self._on_wall(centre, angle, half, poses):
            # skewed by less than a turn step and stopped on the wall: the weld holds the skew,
            # so let go and push it flat with the body (the grip takes it again afterwards)
            job["flatten"] = self.FLATTEN_STEPS
            return self._welded_action(1, 1, grab=0)
        return self._press(i, job, centre)

    def _on_wall(self, centre, angle: float, half, poses: dict) -> bool:
        """True when the plank touches the door's wall face (some point of its outline within 2 cm)."""
        depth = (outline(centre, angle, half) - poses["mid"]) @ poses["normal"]
        return float(depth.min()) < 0.02

    def _turn_left(self, weld: dict, short: float) -> float:
        """The box turn (rad) still to make, the chosen way round (``short``: the shorter way's;
        within half a turn step of the goal the turn is done, whichever side it lies)."""
        way = weld["way"]
        if way and short * way < 0 and abs(short) > 0.5 * self.env.config.turn_step:
            return short + way * 2.0 * math.pi
        return short

    def _press(self, i: int, job: dict, centre: np.ndarray) -> np.ndarray:
        """Drive the plank to its goal: the parking spot while a hider is outside, else the
        covering pose; along the wall and towards it, braking on each axis."""
        env, poses = self.env, job["poses"]
        normal, along = poses["normal"], poses["along"]
        goal = poses["cover"] if self._others_inside(i, poses) else job["stage"]
        velocity = self._velocity[i]
        depth = float((centre - poses["mid"]) @ normal) - 0.5 * env.config.box_dimensions[1]
        # aim PRESS past the wall face (the wall stops it), braking on the way
        towards = self._slide(depth + plank_handling.PRESS, float(velocity @ -normal)) if depth > self.FLAT else 0.0
        sideways = self._slide(float((goal - centre) @ along), float(velocity @ along))
        if depth > 1.0 and abs(sideways):  # far off the wall: head for a spot in front of the goal
            target = goal + normal * 0.5
            direction = target - centre
            return self._welded_action(*plank_handling.closest_move(direction))
        command = -normal * towards + sideways * along
        dx, dy = (1 + int(np.sign(round(float(c), 6))) for c in command)
        return self._welded_action(dx, dy)

    def _swept(self, i: int, box: int, turn: float) -> np.ndarray:
        """(M, 2) points, relative to agent ``i``, that the outline of the plank it holds passes
        through as it swings by ``turn`` rad (box angle) about the agent."""
        env = self.env
        pivot, centre, angle = env.agent_positions[i], env.box_positions[box], float(env.box_angles[box])
        half = env.box_half_extents[box]
        steps = np.linspace(0.0, turn, max(2, int(math.ceil(abs(turn) / 0.15)) + 1))
        return np.concatenate([outline(rotation(t) @ (centre - pivot), angle + t, half) for t in steps])

    def _clear(self, box: int, points: np.ndarray) -> np.ndarray:
        """(C,) for (C, M, 2) points: True where all M keep :attr:`SWEEP_GAP` from the walls and the other planks."""
        env = self.env
        flat = points.reshape(-1, 2)
        gaps = plank_handling.clearance(flat, env.arena.static_boxes)
        others = [k for k in range(len(env.box_positions)) if k != box]
        if others:
            planks = point_rectangle_distances(flat, env.box_positions[others], env.box_angles[others], env.box_half_extents[others])
            gaps = np.minimum(gaps, planks.min(axis=1))
        return (gaps.reshape(points.shape[:2]) >= self.SWEEP_GAP).all(axis=1)

    def _sweep_clear(self, i: int, box: int, turn: float) -> bool:
        """True when the plank held by agent ``i`` swings by ``turn`` rad (box angle) about the agent
        without coming within :attr:`SWEEP_GAP` of a wall or another plank."""
        swept = self.env.agent_positions[i] + self._swept(i, box, turn)
        return bool(self._clear(box, swept[None])[0])

    def _to_turn_spot(self, i: int, box: int, turns: tuple[float, float], job: dict) -> np.ndarray:
        """Carry the plank (without turning it) to the nearest spot where it can swing round one of the
        ways ``turns``: on a grid of spots around the agent, inside the room and clear of walls, the one
        with the least walk plus a third of the distance the turned plank then lies from its goal."""
        env = self.env
        position, centre = env.agent_positions[i], env.box_positions[box]
        radius = float(env.arena.radii[i])
        offsets = np.stack(np.meshgrid(*(np.arange(-2.0, 2.01, 0.25),) * 2), axis=-1).reshape(-1, 2)
        spots = position + offsets
        ok = env.room.contains(spots) & (plank_handling.clearance(spots, env.arena.static_boxes) >= radius + 0.02)
        offsets, spots = offsets[ok], spots[ok]
        goal = job["stage"] if not self._others_inside(i, job["poses"]) else job["poses"]["cover"]
        best, target = math.inf, None
        for turn in turns:
            swept = self._swept(i, box, turn)
            clear = self._clear(box, spots[:, None, :] + swept[None])
            if clear.any():
                turned = spots[clear] + rotation(turn) @ (centre - position)
                cost = np.hypot(*offsets[clear].T) + np.hypot(*(turned - goal).T) / 3.0
                k = int(np.argmin(cost))
                if cost[k] < best:
                    best, target = float(cost[k]), spots[clear][k]
        if target is None:  # nowhere: towards the middle of the room
            target = np.mean([cell_centre(c) for c in env.room.cells], axis=0)
        velocity = self._velocity[i]
        dx = self._slide(float(target[0] - position[0]), float(velocity[0]))
        dy = self._slide(float(target[1] - position[1]), float(velocity[1]))
        return self._welded_action(1 + int(dx), 1 + int(dy))

    def _welded_action(self, dx: int, dy: int, turn: int = 1, grab: int = 1, lock: int = 0) -> np.ndarray:
        """An action for a holder: no turn unless asked (a turn swings the plank)."""
        return np.array([dx, dy, turn, grab, lock], dtype=np.int64)
