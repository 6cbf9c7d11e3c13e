"""The envs the ``marl`` command knows, by short name, and how CLI options map to their keywords.

Each entry names the versioned module (imported only when used) and a
function turning parsed CLI arguments into ``parallel_env`` keywords, so
``marl render``, ``marl train`` and ``marl eval`` share one table.
"""

from __future__ import annotations

import argparse
import importlib
from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class EnvEntry:
    """module: the versioned env module; add_options / kwargs: its CLI options and their mapping."""

    module: str
    add_options: Callable[[argparse.ArgumentParser], None]
    kwargs: Callable[[argparse.Namespace], dict]

    def load(self):
        return importlib.import_module(self.module)


def _shared_options(parser: argparse.ArgumentParser) -> None:
    """``--layout`` and ``--max-cycles``, which every env takes: added once per parser, default None,
    so that each env's kwargs function fills in its own default."""
    if "--layout" in parser._option_string_actions:
        return
    group = parser.add_argument_group("options of every env")
    group.add_argument(
        "--layout",
        default=None,
        help="built-in layout or a plan file (default: the env's own; warehouse: garment, hide_and_seek: quadrant)",
    )
    group.add_argument(
        "--max-cycles", type=int, default=None, help="steps per episode (default: warehouse 500, hide_and_seek 240)"
    )


def _or(value, default):
    return default if value is None else value


def _warehouse_options(parser: argparse.ArgumentParser) -> None:
    _shared_options(parser)
    group = parser.add_argument_group("warehouse options")
    group.add_argument("--robots", type=int, default=4, help="fleet size (default 4)")
    group.add_argument("--slip", type=float, default=0.1, help="probability of veering to each side (default 0.1)")
    group.add_argument("--agent-id", action="store_true", help="observations end with a one-hot robot id (for a shared policy)")


def layout_argument(value: str):
    """A built-in layout name, or the path of a text file holding a floor plan (returned as its rows).

    Rows, not text, so that a one-row plan is never mistaken for a layout name
    and run.json can record the plan itself.
    """
    from pathlib import Path

    from marl import floorplan

    path = Path(value)
    if path.suffix == ".txt" or path.is_file():
        if not path.is_file():
            raise ValueError(f"--layout: no such floor-plan file {value!r}")
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as error:
            raise ValueError(f"--layout: cannot read floor-plan file {value!r} ({error})") from None
        return list(floorplan.parse(text, name=path.stem, extra_chars="").rows)
    return value


def _warehouse_kwargs(args: argparse.Namespace) -> dict:
    return {
        "layout": layout_argument(_or(args.layout, "garment")),
        "n_robots": args.robots,
        "max_cycles": _or(args.max_cycles, 500),
        "slip": args.slip,
        **({"agent_id": True} if getattr(args, "agent_id", False) else {}),
    }


def _hide_and_seek_options(parser: argparse.ArgumentParser) -> None:
    _shared_options(parser)
    group = parser.add_argument_group("hide_and_seek options")
    group.add_argument("--hiders", type=int, default=2, help="hider team size (default 2)")
    group.add_argument("--seekers", type=int, default=2, help="seeker team size (default 2)")
    group.add_argument("--boxes", type=int, default=2, help="movable boxes (default 2)")
    group.add_argument(
        "--prep-fraction", type=float, default=0.4, help="share of the episode seekers are frozen (default 0.4)"
    )
    group.add_argument("--rays", type=int, default=30, help="range-finder rays per agent (default 30)")


def _hide_and_seek_kwargs(args: argparse.Namespace) -> dict:
    return {
        "layout": layout_argument(_or(args.layout, "quadrant")),
        "n_hiders": args.hiders,
        "n_seekers": args.seekers,
        "n_boxes": args.boxes,
        "max_cycles": _or(args.max_cycles, 240),
        "prep_fraction": args.prep_fraction,
        "n_rays": args.rays,
    }


ENVS: dict[str, EnvEntry] = {
    "warehouse": EnvEntry("envs.warehouse_v0", _warehouse_options, _warehouse_kwargs),
    "hide_and_seek": EnvEntry("envs.hide_and_seek_v0", _hide_and_seek_options, _hide_and_seek_kwargs),
}


def get(name: str) -> EnvEntry:
    if name not in ENVS:
        raise ValueError(f"env: unknown env {name!r}; known envs are {sorted(ENVS)}")
    return ENVS[name]
