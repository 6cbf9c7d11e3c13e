"""Frames of hide-and-seek: vision cones cut by line of sight, sight lines, boxes by lock state, a phase bar.

Hiders are blue, seekers red. Each agent's cone is drawn translucent in its
team colour and stops at walls and boxes (a fan of rays cast with the same
batched geometry the env uses); a red line joins each seeker to every hider it
sees (teammates' sight lines are not drawn: a line always means "a hider is
seen"), and a seen hider wears a yellow ring. Boxes are tan when free, blue when
locked by hiders, red when locked by seekers; a dark line marks a grab joint.
Thin walls are drawn as the arena's rectangles. The bar along the top edge (8 px)
shows the episode's progress: grey while in preparation, green once play has
started, with a dark tick where preparation ends. A caption band below the frame
says the step, the phase and whether a hider is seen, and keys every mark (:data:`LEGEND`),
so a frame reads without the README.
"""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw

from marl import render as rendering
from marl.geometry import heading_vectors, ray_box_distances, ray_segment_distances, rectangle_corners, rectangle_edges
from marl.floorplan import FloorPlan

HIDER_RGB = (40, 110, 220)
SEEKER_RGB = (215, 50, 40)
BOX_RGB = (196, 156, 98)
HIDER_LOCK_RGB = (120, 160, 235)
SEEKER_LOCK_RGB = (235, 130, 120)
JOINT_RGB = (40, 30, 20)
PREP_RGB = (150, 150, 150)
PLAY_RGB = (60, 170, 80)
#: Box fill by the team that locked it (None: free).
LOCK_FILLS = {None: BOX_RGB, "hider": HIDER_LOCK_RGB, "seeker": SEEKER_LOCK_RGB}
#: Rays per vision cone drawn.
CONE_RAYS = 41


SEEN_RGB = (250, 210, 30)
#: Height of the phase bar in pixels.
BAR_PX = 8
#: A vision cone's colour over the floor (the hiders' translucent blue).
CONE_KEY_RGB = (190, 205, 228)

#: The key under every frame: (what, colour, shape) for :func:`marl.render.with_caption`.
LEGEND = (
    ("hider", HIDER_RGB, "dot"),
    ("seeker", SEEKER_RGB, "dot"),
    ("vision cone", CONE_KEY_RGB, "square"),
    ("seen hider", SEEN_RGB, "ring"),
    ("seeker sees hider", SEEKER_RGB, "line"),
    ("box", BOX_RGB, "square"),
    ("locked by hiders", HIDER_LOCK_RGB, "square"),
    ("locked by seekers", SEEKER_LOCK_RGB, "square"),
    ("grabbed (holder to box)", JOINT_RGB, "line"),
    ("top bar: preparation", PREP_RGB, "square"),
    ("play", PLAY_RGB, "square"),
)


def floor(plan: FloorPlan, walls: np.ndarray | None = None) -> Image.Image:
    """The static layer; with ``walls`` (the arena's wall rectangles) thin walls over a floor of wall-free cells."""
    if walls is None:
        return rendering.draw_floor(plan)
    open_plan = FloorPlan(tuple(row.replace("#", ".") for row in plan.rows), plan.name, plan.extra_chars)
    image = rendering.draw_floor(open_plan)
    draw = ImageDraw.Draw(image)
    s = rendering.DEFAULT_SCALE
    for x0, y0, x1, y1 in np.asarray(walls).tolist():
        draw.rectangle((x0 * s, y0 * s, x1 * s - 1, y1 * s - 1), fill=rendering.WALL_RGB)
    return image


def team_colours(is_hider: np.ndarray) -> list[tuple[int, int, int]]:
    return [HIDER_RGB if h else SEEKER_RGB for h in is_hider.tolist()]


def _cones(env) -> list[np.ndarray]:
    """One visibility polygon per agent: its centre, then where each cone ray stops."""
    cfg = env.config
    positions = env.agent_positions
    n = len(positions)
    reach = min(cfg.vision_range, math.hypot(env.plan.width, env.plan.height))
    spread = np.linspace(-cfg.vision_half_angle, cfg.vision_half_angle, CONE_RAYS)
    angles = (env.agent_headings[:, None] + spread[None, :]).reshape(-1)
    directions = heading_vectors(angles)
    origins = np.repeat(positions, CONE_RAYS, axis=0)
    dist = ray_box_distances(origins, directions, env.arena.static_boxes, reach)
    if cfg.n_boxes:
        starts, ends = rectangle_edges(env.box_positions, env.box_angles, env.box_half_extents)
        dist = np.minimum(dist, ray_segment_distances(origins, directions, starts, ends, reach))
    hits = (origins + directions * dist[:, None]).reshape(n, CONE_RAYS, 2)
    return [np.vstack([positions[i], hits[i]]) for i in range(n)]


def frame(env, floor_image: Image.Image) -> np.ndarray:
    """The RGB frame of ``env``'s current state over its pre-drawn floor."""
    colours = team_colours(env.is_hider)
    positions, box_positions = env.agent_positions, env.box_positions
    image = rendering.draw_translucent_polygons(floor_image, _cones(env), colours, alpha=55)
    if env.config.n_boxes:
        corners = rectangle_corners(box_positions, env.box_angles, env.box_half_extents)
        locks = env.box_locks
        rendering.draw_polygons(image, corners, [LOCK_FILLS[team] for team in locks])
        draw = ImageDraw.Draw(image)
        s = rendering.DEFAULT_SCALE
        for (x, y), team in zip(box_positions.tolist(), locks):
            if team is not None:  # a padlock mark: a small dark square
                draw.rectangle((x * s - 3, y * s - 3, x * s + 3, y * s + 3), fill=(30, 30, 30))
    is_hider = env.is_hider
    sight = env.sees_agents & (~is_hider)[:, None] & is_hider[None, :]  # seekers seeing hiders only
    seer, seen = np.nonzero(sight)
    rendering.draw_segments(image, positions[seer], positions[seen], [SEEKER_RGB] * len(seer), width=2)
    holding = np.array(list(env.holding.values()), dtype=np.int64)
    holders = np.flatnonzero(holding >= 0)
    rendering.draw_segments(
        image, positions[holders], box_positions[holding[holders]], [JOINT_RGB] * len(holders), width=3
    )
    rendering.draw_headed_discs(image, positions, env.arena.radii, env.agent_headings, colours)
    if len(seen):
        draw = ImageDraw.Draw(image)
        s = rendering.DEFAULT_SCALE
        for j in sorted(set(seen.tolist())):  # a ring around every hider in a seeker's sight
            (x, y), r = positions[j].tolist(), float(env.arena.radii[j]) * s + 3
            draw.ellipse((x * s - r, y * s - r, x * s + r, y * s + r), outline=SEEN_RGB, width=3)
    _phase_bar(image, env)
    return rendering.with_caption(np.asarray(image, dtype=np.uint8), status(env, bool(len(seen))), LEGEND)


def status(env, hider_seen: bool) -> tuple[str, ...]:
    """The caption's state: the step (and where preparation ends), the phase, whether a hider is seen."""
    step, prep = env.step_count, env.prep_steps
    if step < prep:
        return (f"step {step}/{env.config.max_cycles} (preparation to {prep})", "preparation: seekers frozen")
    return (f"step {step}/{env.config.max_cycles}", "play", "a hider is seen" if hider_seen else "no hider seen")


def _phase_bar(image: Image.Image, env) -> None:
    cfg = env.config
    width = image.size[0]
    draw = ImageDraw.Draw(image)
    done = int(round(width * env.step_count / cfg.max_cycles))
    prep_end = int(round(width * env.prep_steps / cfg.max_cycles))
    bottom = BAR_PX - 1
    draw.rectangle((0, 0, width - 1, bottom), fill=(210, 210, 210))
    if done:
        draw.rectangle((0, 0, min(done, prep_end) - 1, bottom), fill=PREP_RGB) if min(done, prep_end) else None
        if done > prep_end:
            draw.rectangle((prep_end, 0, done - 1, bottom), fill=PLAY_RGB)
    if 0 < prep_end < width:
        draw.rectangle((prep_end - 1, 0, prep_end, bottom), fill=(30, 30, 30))
