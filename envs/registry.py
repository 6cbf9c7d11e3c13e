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


def _warehouse_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("warehouse options")
    group.add_argument("--layout", default="garment", help="built-in layout (tiny, garment, large) or a plan file")
    group.add_argument("--robots", type=int, default=4, help="fleet size (default 4)")
    group.add_argument("--max-cycles", type=int, default=500, help="steps per episode (default 500)")
    group.add_argument("--slip", type=float, default=0.1, help="probability of veering to each side (default 0.1)")


def layout_argument(value: str):
    """A built-in layout name, or the path of a text file holding a floor plan."""
    from pathlib import Path

    path = Path(value)
    if path.suffix == ".txt" or path.is_file():
        if not path.is_file():
            raise ValueError(f"--layout: no such floor-plan file {value!r}")
        return path.read_text()
    return value


def _warehouse_kwargs(args: argparse.Namespace) -> dict:
    return {
        "layout": layout_argument(args.layout),
        "n_robots": args.robots,
        "max_cycles": args.max_cycles,
        "slip": args.slip,
    }


ENVS: dict[str, EnvEntry] = {
    "warehouse": EnvEntry("envs.warehouse_v0", _warehouse_options, _warehouse_kwargs),
}


def get(name: str) -> EnvEntry:
    if name not in ENVS:
        raise ValueError(f"env: unknown env {name!r}; known envs are {sorted(ENVS)}")
    return ENVS[name]
