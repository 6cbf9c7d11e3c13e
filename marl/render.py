"""Headless rendering: arena state to RGB arrays, and frame dumps to PNG / GIF / MP4.

Drawing uses Pillow on an in-memory image, so no display, X server or SDL
driver is ever needed. Envs call :func:`draw_floor` once per reset (the
static layer) and :func:`draw_agents` per frame on a copy of it.
Files are written atomically (:func:`marl.files.write_atomic`), so an
interrupted dump never leaves a half-written frame behind.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from marl.files import write_atomic
from marl.floorplan import WALL, FloorPlan

#: Pixels per metre (per cell) in rendered frames.
DEFAULT_SCALE = 32

FLOOR_RGB = (236, 236, 230)
GRID_RGB = (214, 214, 206)
WALL_RGB = (70, 72, 80)
LOAD_RGB = (245, 190, 60)  # the mark of an agent carrying something (a warehouse robot's part)
CONTACT_RGB = (230, 40, 40)
#: Agent colours: none may be mistaken for the carried mark (gold), the red contact dot or an
#: env's station colours (the warehouse's Cutting blue and Makeup green); each lies at least 40
#: CIELAB units (Delta E 1976) from those, 30 from the floor and walls (tests/test_frame_legend.py
#: measures it).
ROBOT_PALETTE = (
    (150, 90, 160),
    (143, 89, 2),
    (214, 96, 191),
    (40, 40, 110),
    (120, 120, 40),
    (160, 30, 110),
    (100, 50, 20),
    (94, 60, 160),
)

CAPTION_RGB = (250, 250, 246)
CAPTION_TEXT_RGB = (30, 30, 30)
#: Height (pixels) of one line of a caption band.
CAPTION_LINE = 14

#: Cell colours of a plan with no colours of its own: walls dark, everything else floor.
WALL_COLOURS = {WALL: WALL_RGB}


def draw_floor(plan: FloorPlan, scale: int = DEFAULT_SCALE, cell_colours: Mapping[str, tuple[int, int, int]] = WALL_COLOURS) -> Image.Image:
    """The static layer: floor, grid lines, and each cell in its character's colour from
    ``cell_colours`` (an env adds its stations to the walls; other cells are floor)."""
    image = Image.new("RGB", (plan.width * scale, plan.height * scale), FLOOR_RGB)
    draw = ImageDraw.Draw(image)
    for r, row in enumerate(plan.rows):
        for c, ch in enumerate(row):
            box = (c * scale, r * scale, (c + 1) * scale - 1, (r + 1) * scale - 1)
            draw.rectangle(box, fill=cell_colours.get(ch, FLOOR_RGB), outline=GRID_RGB)
    return image


def robot_colour(index: int) -> tuple[int, int, int]:
    return ROBOT_PALETTE[index % len(ROBOT_PALETTE)]


def draw_agents(
    floor: Image.Image,
    positions: np.ndarray,
    radii: np.ndarray,
    loaded: Sequence[bool],
    contacts: Iterable[tuple[float, float]] = (),
    scale: int = DEFAULT_SCALE,
) -> np.ndarray:
    """Draw robots (coloured discs, a gold square when loaded) and contact points on a copy of ``floor``."""
    image = floor.copy()
    draw = ImageDraw.Draw(image)
    for i, ((x, y), radius) in enumerate(zip(positions.tolist(), radii.tolist())):
        cx, cy, r = x * scale, y * scale, radius * scale
        draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=robot_colour(i), outline=(20, 20, 20))
        if loaded[i]:
            h = r * 0.5
            draw.rectangle((cx - h, cy - h, cx + h, cy + h), fill=LOAD_RGB, outline=(90, 60, 0))
    for x, y in contacts:
        cx, cy, r = x * scale, y * scale, max(2.0, scale * 0.12)
        draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=CONTACT_RGB)
    return np.asarray(image, dtype=np.uint8)


def _caption_font():
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=11)  # Pillow's own TrueType font where FreeType is built in
    except (TypeError, OSError, ImportError):
        return ImageFont.load_default()


def with_caption(frame: np.ndarray, status: Sequence[str], legend: Sequence[tuple[str, tuple[int, int, int], str]] = ()) -> np.ndarray:
    """``frame`` with a caption band below it: the ``status`` items (``"step 12/500"``,
    ``"deliveries 3"``, ...) and a legend of ``(what, colour, "square" | "dot" | "ring" | "line")``
    swatches, wrapped to the frame's width."""
    font = _caption_font()
    width = frame.shape[1]
    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    items = [(text, None, None) for text in status] + list(legend)
    lines: list[list] = [[]]
    x = 4
    for text, colour, shape in items:
        w = int(probe.textlength(text, font=font)) + (14 if colour is not None else 0) + 12
        if lines[-1] and x + w > width:
            lines.append([])
            x = 4
        lines[-1].append((x, text, colour, shape))
        x += w
    band = Image.new("RGB", (width, CAPTION_LINE * len(lines) + 4), CAPTION_RGB)
    draw = ImageDraw.Draw(band)
    for row, line in enumerate(lines):
        y = 2 + row * CAPTION_LINE
        for x, text, colour, shape in line:
            if colour is not None:
                box = (x, y + 2, x + 9, y + 11)
                if shape == "dot":
                    draw.ellipse(box, fill=colour)
                elif shape == "ring":
                    draw.ellipse(box, outline=colour, width=2)
                elif shape == "line":
                    draw.line((box[0], box[3] - 1, box[2], box[1] + 1), fill=colour, width=2)
                else:
                    draw.rectangle(box, fill=colour, outline=(90, 90, 90))
                x += 14
            draw.text((x, y), text, fill=CAPTION_TEXT_RGB, font=font)
    return np.concatenate([frame, np.asarray(band, dtype=np.uint8)], axis=0)


def save_png(frame: np.ndarray, path: str | os.PathLike) -> Path:
    """Write one RGB frame as PNG, atomically."""
    return write_atomic(path, lambda tmp: Image.fromarray(frame).save(tmp, format="PNG"))


def save_gif(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: float) -> Path:
    """Write frames as a looping animated GIF, atomically."""
    if not frames:
        raise ValueError("frames: need at least one frame to write a GIF")
    images = [Image.fromarray(f) for f in frames]
    duration_ms = max(20, int(round(1000.0 / fps)))

    def write(tmp: Path) -> None:
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=duration_ms, loop=0
        )

    return write_atomic(path, write)


def mp4_available() -> bool:
    """True when imageio with an ffmpeg backend is installed (the MP4 writer is optional)."""
    try:
        import imageio  # noqa: F401
        import imageio_ffmpeg
    except ImportError:
        return False
    try:
        imageio_ffmpeg.get_ffmpeg_exe()  # the binary, not just the package
    except (RuntimeError, OSError):
        return False
    return True


def save_mp4(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: float) -> Path:
    """Write frames as H.264 MP4 through imageio-ffmpeg, atomically."""
    import imageio.v2 as imageio

    def write(tmp: Path) -> None:
        # libx264 wants even dimensions; pad by one pixel where needed.
        with imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", macro_block_size=1) as w:
            for f in frames:
                h, wd = f.shape[:2]
                w.append_data(np.pad(f, ((0, h % 2), (0, wd % 2), (0, 0)), mode="edge"))

    return write_atomic(path, write)


# --- shapes for envs with headings, boxes and vision -------------------------------------


def draw_translucent_polygons(
    image: Image.Image,
    polygons: Iterable[np.ndarray],
    colours: Iterable[tuple[int, int, int]],
    alpha: int = 60,
    scale: int = DEFAULT_SCALE,
) -> Image.Image:
    """Blend filled polygons (each (k, 2) in metres) over ``image``; returns a new RGB image.

    For vision cones and other areas that must not hide what lies beneath them.
    """
    overlay = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    for polygon, colour in zip(polygons, colours):
        points = [(x * scale, y * scale) for x, y in np.asarray(polygon).tolist()]
        if len(points) >= 3:
            draw.polygon(points, fill=(*colour, alpha))
    return Image.alpha_composite(image.convert("RGBA"), overlay).convert("RGB")


def draw_polygons(
    image: Image.Image,
    polygons: Iterable[np.ndarray],
    fills: Iterable[tuple[int, int, int]],
    outline: tuple[int, int, int] = (30, 30, 30),
    scale: int = DEFAULT_SCALE,
) -> None:
    """Draw filled, outlined polygons (each (k, 2) in metres) on ``image`` in place (e.g. rotated boxes)."""
    draw = ImageDraw.Draw(image)
    for polygon, fill in zip(polygons, fills):
        draw.polygon([(x * scale, y * scale) for x, y in np.asarray(polygon).tolist()], fill=fill, outline=outline)


def draw_segments(
    image: Image.Image,
    starts: np.ndarray,
    ends: np.ndarray,
    colours: Iterable[tuple[int, int, int]],
    width: int = 2,
    scale: int = DEFAULT_SCALE,
) -> None:
    """Draw line segments (metres) on ``image`` in place (sight lines, joints)."""
    draw = ImageDraw.Draw(image)
    for (x0, y0), (x1, y1), colour in zip(np.asarray(starts).tolist(), np.asarray(ends).tolist(), colours):
        draw.line((x0 * scale, y0 * scale, x1 * scale, y1 * scale), fill=colour, width=width)


def draw_headed_discs(
    image: Image.Image,
    centres: np.ndarray,
    radii: np.ndarray,
    headings: np.ndarray,
    fills: Iterable[tuple[int, int, int]],
    scale: int = DEFAULT_SCALE,
) -> None:
    """Draw agents as discs with a white tick from the centre along the heading (from east towards north)."""
    draw = ImageDraw.Draw(image)
    for (x, y), radius, heading, fill in zip(np.asarray(centres).tolist(), np.asarray(radii).tolist(),
                                             np.asarray(headings).tolist(), fills):
        cx, cy, r = x * scale, y * scale, radius * scale
        draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=fill, outline=(20, 20, 20))
        tip = (cx + r * np.cos(heading), cy - r * np.sin(heading))
        draw.line((cx, cy, *tip), fill=(255, 255, 255), width=max(1, int(scale * 0.08)))
