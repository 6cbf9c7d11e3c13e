"""Value heat maps with policy arrows, drawn with Pillow (no matplotlib, no display).

One *panel* is a floor plan coloured by a value per cell (a viridis-like ramp shared
by all panels of a picture), walls dark, each free cell labelled with its value and an
arrow for its action (a dot for "stay", nothing for terminals). Panels stack
vertically under their titles, above a colour bar labelled with what the colours measure
(``bar_label``) and a key to the outlined cells (an env's stations, terminals), so a map
reads without the text around it. Files are written atomically.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from marl.floorplan import WALL, FloorPlan
from marl.files import write_atomic

#: Anchors of a viridis-like ramp, low to high.
RAMP = np.array([(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)], dtype=np.float64)
WALL_RGB = (60, 62, 70)
BACKGROUND = (255, 255, 255)
TEXT_RGB = (20, 20, 20)
TERMINAL_OUTLINE = (200, 30, 30)

#: Unit direction (dx, dy) in image coordinates (y down) per action name.
DIRECTIONS = {"north": (0, -1), "south": (0, 1), "west": (-1, 0), "east": (1, 0)}


@dataclass
class Panel:
    """One map: ``values`` (H, W) with NaN on walls, ``actions`` (H, W) action names or None."""

    title: str
    plan: FloorPlan
    values: np.ndarray
    actions: list[list[str | None]]
    terminals: set = field(default_factory=set)  # cells outlined as terminal
    #: Cell character -> (outline colour, what it marks): an env's stations (e.g. the warehouse's
    #: Cutting and Makeup), each named in the picture's key.
    outlines: dict = field(default_factory=dict)


def colour(value: float, low: float, high: float) -> tuple[int, int, int]:
    t = 0.5 if high <= low else float(np.clip((value - low) / (high - low), 0.0, 1.0))
    x = t * (len(RAMP) - 1)
    i = min(int(x), len(RAMP) - 2)
    rgb = RAMP[i] + (x - i) * (RAMP[i + 1] - RAMP[i])
    return tuple(int(round(v)) for v in rgb)


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType sizes
        return ImageFont.load_default()


def _text_colour(rgb) -> tuple[int, int, int]:
    return (0, 0, 0) if 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2] > 140 else (255, 255, 255)


def _format(value: float) -> str:
    return f"{value:.2f}" if abs(value) < 100 else f"{value:.0f}"


def _arrow(draw: ImageDraw.ImageDraw, cx: float, cy: float, action: str, size: float, fill) -> None:
    if action == "stay":
        r = size * 0.12
        draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=fill)
        return
    dx, dy = DIRECTIONS[action]
    half = size * 0.3
    tail, tip = (cx - dx * half, cy - dy * half), (cx + dx * half, cy + dy * half)
    draw.line((tail, tip), fill=fill, width=max(2, int(size * 0.06)))
    head = size * 0.16
    base = (tip[0] - dx * head, tip[1] - dy * head)
    px, py = -dy * head * 0.7, dx * head * 0.7
    draw.polygon([tip, (base[0] + px, base[1] + py), (base[0] - px, base[1] - py)], fill=fill)


def draw_panels(panels: list[Panel], scale: int = 56, bar_label: str = "value") -> Image.Image:
    """All panels on one image with a shared colour scale, a colour bar named ``bar_label`` and a
    key to the outlines the panels use."""
    if not panels:
        raise ValueError("panels: need at least one panel to draw")
    finite = np.concatenate([p.values[np.isfinite(p.values)] for p in panels])
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    key = _key(panels)
    title_h, bar_h, pad = int(scale * 0.6), int(scale * (1.25 + 0.45 * bool(key))), int(scale * 0.25)
    title_font, value_font = _font(max(10, int(scale * 0.32))), _font(max(8, int(scale * 0.22)))
    measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    side = int(scale * 0.3)  # a key swatch
    title_w = max([measure.textlength(p.title, font=title_font) for p in panels] + [measure.textlength(bar_label, font=title_font)]
                  + [sum(side + 18 + measure.textlength(label, font=value_font) for label, _ in key)])
    width = int(max(max(p.plan.width for p in panels) * scale, title_w)) + 2 * pad
    height = sum(title_h + p.plan.height * scale + pad for p in panels) + bar_h + pad
    image = Image.new("RGB", (width, height), BACKGROUND)
    draw = ImageDraw.Draw(image)
    y0 = pad // 2
    for panel in panels:
        draw.text((pad, y0 + title_h * 0.15), panel.title, fill=TEXT_RGB, font=title_font)
        y0 += title_h
        for r, row in enumerate(panel.plan.rows):
            for c, ch in enumerate(row):
                box = (pad + c * scale, y0 + r * scale, pad + (c + 1) * scale - 1, y0 + (r + 1) * scale - 1)
                value = panel.values[r, c]
                if ch == WALL or not np.isfinite(value):
                    draw.rectangle(box, fill=WALL_RGB)
                    continue
                fill = colour(value, low, high)
                outline = TERMINAL_OUTLINE if (r, c) in panel.terminals else panel.outlines.get(ch, ((255, 255, 255), ""))[0]
                draw.rectangle(box, fill=fill, outline=outline, width=3 if outline != (255, 255, 255) else 1)
                ink = _text_colour(fill)
                cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
                draw.text((cx, box[1] + scale * 0.05), _format(value), fill=ink, font=value_font, anchor="ma")
                action = panel.actions[r][c]
                if action is not None:
                    _arrow(draw, cx, cy + scale * 0.12, action, scale, ink)
        y0 += panel.plan.height * scale + pad
    # Colour bar, as wide as the widest map.
    bar_w = max(p.plan.width for p in panels) * scale
    for i in range(bar_w):
        draw.line(((pad + i, y0), (pad + i, y0 + scale * 0.36)), fill=colour(low + (high - low) * i / max(bar_w - 1, 1), low, high))
    draw.text((pad, y0 + scale * 0.4), _format(low), fill=TEXT_RGB, font=value_font)
    draw.text((pad + bar_w, y0 + scale * 0.4), _format(high), fill=TEXT_RGB, font=value_font, anchor="ra")
    draw.text((pad, y0 + scale * 0.75), bar_label, fill=TEXT_RGB, font=title_font)
    x, y = pad, y0 + scale * 1.25
    for label, rgb in key:  # outlined swatches, as the cells are drawn
        draw.rectangle((x, y, x + side, y + side), fill=BACKGROUND, outline=rgb, width=3)
        draw.text((x + side + 6, y + side / 2), label, fill=TEXT_RGB, font=value_font, anchor="lm")
        x += side + 18 + int(measure.textlength(label, font=value_font))
    return image


def _key(panels: list[Panel]) -> list[tuple[str, tuple[int, int, int]]]:
    """(what, outline colour) of every outline the panels draw, each once, in order."""
    key = {}
    for panel in panels:
        for rgb, label in panel.outlines.values():
            key.setdefault(label, rgb)
        if panel.terminals:
            key.setdefault("terminal", TERMINAL_OUTLINE)
    return list(key.items())


def save_value_map(path: str | os.PathLike, panels: list[Panel], scale: int = 56, bar_label: str = "value") -> Path:
    """Draw the panels (:func:`draw_panels`) and write a PNG atomically."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"plot: the picture is a PNG; give a path ending in .png, got {str(path)!r}")
    image = draw_panels(panels, scale=scale, bar_label=bar_label)
    return write_atomic(path, lambda tmp: image.save(tmp, format="PNG"))
