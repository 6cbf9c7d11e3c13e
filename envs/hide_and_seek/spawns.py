"""Where hide-and-seek's agents and boxes start.

:func:`plan_spawns` is v0's rule (each role on its own plan cells, else on random free
cells; its draws from the episode's generator are exactly v0's, so v0 replays its seeds).
:func:`room_spawns` is v1's: boxes anywhere in the hiders' room that they fit (lying
along x or y, clear of walls and of each other; with the curriculum's probability a box
starts lying across a door instead, or up to the curriculum's ``box_door_distance`` in
front of it), then agents on free cells no box covers: hiders on
their plan cells, in their room or anywhere (``hider_spawn``; in the room with the
curriculum's ``hider_room_probability``), seekers on their plan cells or anywhere; with the
curriculum's ``hider_behind_box_probability`` the first hider starts instead just behind the
first door-start box, facing the door (:func:`_behind`).

Both return (agent centres (N, 2), box centres (B, 2), box angles (B,), headings): headings
maps an agent's index to the heading it must start with; the others' are the env's random draw.
"""

from __future__ import annotations

import math

import numpy as np

from marl.geometry import point_rectangle_distances
from envs.hide_and_seek.layouts import BOX, HIDER_SPAWN, SEEKER_SPAWN
from marl.floorplan import FloorPlan, cell_centre

from envs.hide_and_seek import forts

#: Clearance (m) kept between a spawned box and walls, other boxes and agent centres (+ radius).
CLEARANCE = 0.05
#: Draws per box before the spawner gives up.
TRIES = 200


def plan_spawns(plan: FloorPlan, n_hiders: int, n_seekers: int, n_boxes: int, rng: np.random.Generator):
    """v0: cell centres for hiders, seekers and boxes: each role on its own plan cells, else on free ones."""
    roles = ((HIDER_SPAWN, n_hiders), (SEEKER_SPAWN, n_seekers), (BOX, n_boxes))
    chosen: dict[str, list] = {}
    used: set = set()
    for char, count in roles:  # roles with their own cells first
        cells = plan.cells(char)
        if cells:
            chosen[char] = [cells[i] for i in rng.permutation(len(cells))[:count]]
            used.update(chosen[char])
    free = [cell for cell in plan.free_cells if cell not in used]
    order = [free[i] for i in rng.permutation(len(free))]
    for char, count in roles:  # then the others, from the free cells left
        if char not in chosen:
            chosen[char], order = order[:count], order[count:]
    agents = chosen[HIDER_SPAWN] + chosen[SEEKER_SPAWN]
    agent_xy = np.array([cell_centre(c) for c in agents], dtype=np.float64).reshape(-1, 2)
    box_xy = np.array([cell_centre(c) for c in chosen[BOX]], dtype=np.float64).reshape(-1, 2)
    return agent_xy, box_xy, np.zeros(n_boxes), {}


def _aabb(centre, angle: float, dims) -> tuple[float, float, float, float]:
    length, width = dims
    hx, hy = (0.5 * width, 0.5 * length) if abs(math.sin(angle)) > 0.5 else (0.5 * length, 0.5 * width)
    return centre[0] - hx, centre[1] - hy, centre[0] + hx, centre[1] + hy


def _overlaps(a, b, margin: float) -> bool:
    return a[0] < b[2] + margin and b[0] < a[2] + margin and a[1] < b[3] + margin and b[1] < a[3] + margin


def _fits(box, static: list, boxes: list, dims) -> bool:
    """The box (an AABB) keeps CLEARANCE from every wall and every box placed so far."""
    return not any(_overlaps(box, w, CLEARANCE) for w in static) and not any(
        _overlaps(box, _aabb(c, a, dims), CLEARANCE) for c, a in boxes
    )


def _near_door(door, wall_thickness: float, dims, distance: float, static: list, boxes: list, rng,
               min_distance: float = 0.0) -> tuple[np.ndarray, float]:  # fmt: skip
    """A box lying across ``door`` inside the room, moved into the room by a random distance in
    [min(``min_distance``, ``distance``), ``distance``] m along the door's normal (the first of
    TRIES draws that keeps it clear of walls and boxes; none: across the door). ``distance`` 0
    draws nothing."""
    centre, angle = forts.covering_pose(door, wall_thickness, dims)
    if distance <= 0:
        return centre, angle
    normal = door.opening(wall_thickness)[2]
    for _ in range(TRIES):
        moved = centre + normal * rng.uniform(min(min_distance, distance), distance)
        box = _aabb(moved, angle, dims)
        if _fits(box, static, boxes, dims):
            return moved, angle
    return centre, angle


def _behind(boxes: list, normal, cfg, static: list):
    """Where a hider starts behind the first of ``boxes`` (a door-start box): on the room side of
    it, ``CLEARANCE`` from its face along the door's ``normal``, facing the door (centre,
    heading); None where that spot is not clear of the walls or the other boxes by ``CLEARANCE``."""
    r = cfg.agent_radius
    spot = np.asarray(boxes[0][0], dtype=np.float64) + normal * (0.5 * min(cfg.box_dimensions) + r + CLEARANCE)
    if any(_overlaps(_aabb(spot, 0.0, (2 * r, 2 * r)), w, CLEARANCE) for w in static):
        return None
    if len(boxes) > 1:
        centres, angles = np.array([c for c, _ in boxes[1:]]), np.array([a for _, a in boxes[1:]])
        half = np.tile(0.5 * np.array(cfg.box_dimensions), (len(boxes) - 1, 1))
        if point_rectangle_distances(spot[None], centres, angles, half).min() < r + CLEARANCE:
            return None
    return spot, math.atan2(-normal[1], -normal[0]) % (2.0 * math.pi)


def room_spawns(cfg, plan: FloorPlan, room, walls: np.ndarray, rng: np.random.Generator, door_probability: float,
                room_probability: float = 0.0, door_distance: float = 0.0, door_min_distance: float = 0.0,
                behind_probability: float = 0.0):  # fmt: skip
    """v1: (agent centres (N, 2), box centres (B, 2), box angles (B,), headings) as the module docstring says.

    ``room_probability`` > 0 draws once whether the hiders start in the room; at 0 nothing is
    drawn, so the generator's stream (and every seed's episode) is the same as without it.
    ``door_distance`` / ``door_min_distance``: how far into the room a box that starts at a door
    lies at most / at least (:func:`_near_door`). ``behind_probability`` > 0 with a door-start
    box draws once (after the door-start boxes) whether the first hider starts behind that box
    (:func:`_behind`; the other boxes and agents then keep clear of it; where the spot is not
    clear, it keeps its cell); at 0 nothing is drawn."""
    dims = cfg.box_dimensions
    static = [tuple(w) for w in walls.tolist()] + [(-1.0, -1.0, plan.width + 1.0, 0.0), (-1.0, plan.height, plan.width + 1.0, plan.height + 1.0),
                                                   (-1.0, 0.0, 0.0, plan.height), (plan.width, 0.0, plan.width + 1.0, plan.height)]  # fmt: skip
    boxes: list[tuple[np.ndarray, float]] = []
    door_normals: list[np.ndarray] = []  # the door's normal of each door-start box (the first boxes)
    behind = None  # (centre, heading) of the first hider behind the first door-start box
    keep_out = static  # what a box spawned in the room keeps clear of
    if cfg.box_spawn == "room":
        doors = list(room.doors) if room is not None else []
        for door in doors:
            if len(boxes) < cfg.n_boxes and rng.random() < door_probability:
                boxes.append(_near_door(door, cfg.wall_thickness, dims, door_distance, static, boxes, rng, door_min_distance))
                door_normals.append(door.opening(cfg.wall_thickness)[2])
        if behind_probability > 0 and boxes and rng.random() < behind_probability:
            behind = _behind(boxes, door_normals[0], cfg, static)
            if behind is not None:
                keep_out = static + [_aabb(behind[0], 0.0, (2 * cfg.agent_radius, 2 * cfg.agent_radius))]
        room_cells = sorted(room.cells) if room is not None else list(plan.free_cells)  # 'rooms': no one room
        while len(boxes) < cfg.n_boxes:
            for _ in range(TRIES):
                cell = room_cells[int(rng.integers(len(room_cells)))]
                centre = np.array(cell_centre(cell)) + rng.uniform(-0.5, 0.5, 2)
                angle = 0.5 * math.pi if rng.random() < 0.5 else 0.0
                box = _aabb(centre, angle, dims)
                if _fits(box, keep_out, boxes, dims):
                    boxes.append((centre, angle))
                    break
            else:
                raise ValueError(f"n_boxes: {cfg.n_boxes} boxes of {dims} m do not fit the hiders' room of {plan.name!r}")
    else:  # on the plan's B cells, else on random free cells
        cells = plan.cells(BOX) or list(plan.free_cells)
        for k in rng.permutation(len(cells))[: cfg.n_boxes].tolist():
            boxes.append((np.array(cell_centre(cells[k])), 0.0))
    box_xy = np.array([c for c, _ in boxes], dtype=np.float64).reshape(-1, 2)
    box_angles = np.array([a for _, a in boxes], dtype=np.float64)
    half = np.tile(0.5 * np.array(dims), (len(boxes), 1))

    def clear(cells: list) -> list[bool]:  # all the cells' distances in one batch
        if not len(boxes) or not cells:
            return [True] * len(cells)
        centres = np.array([cell_centre(c) for c in cells])
        ok = point_rectangle_distances(centres, box_xy, box_angles, half).min(axis=1) >= cfg.agent_radius + CLEARANCE
        if behind is not None:  # and of the hider behind the door-start box
            ok &= np.hypot(*(centres - behind[0]).T) >= 2 * cfg.agent_radius + CLEARANCE
        return ok.tolist()

    used: set = set()

    def pick(cells: list, count: int, role: str) -> list:
        cells = [c for c in cells if c not in used]
        cells = [c for c, ok in zip(cells, clear(cells)) if ok]
        if len(cells) < count:
            raise ValueError(f"n_{role}s: only {len(cells)} free cells left for {count} {role}s on {plan.name!r}")
        out = [cells[i] for i in rng.permutation(len(cells))[:count]]
        used.update(out)
        return out

    free = list(plan.free_cells)
    in_room = room_probability > 0 and rng.random() < room_probability
    if in_room and room is not None:
        hider_cells = sorted(room.cells)
    elif cfg.hider_spawn == "plan" and plan.cells(HIDER_SPAWN):
        hider_cells = plan.cells(HIDER_SPAWN)
    elif cfg.hider_spawn == "room" and room is not None:
        hider_cells = sorted(room.cells)
    else:
        hider_cells = free
    hiders = pick(hider_cells, cfg.n_hiders, "hider")
    seekers = pick(plan.cells(SEEKER_SPAWN) or free, cfg.n_seekers, "seeker")
    agent_xy = np.array([cell_centre(c) for c in hiders + seekers], dtype=np.float64).reshape(-1, 2)
    headings = {}
    if behind is not None:
        agent_xy[0], headings[0] = behind
    return agent_xy, box_xy, box_angles, headings
