"""Hide-and-seek's entries in the env registry (:mod:`envs.registry`): v1 as ``hide_and_seek``, v2 (tuned for learnability), v0 for its old runs."""

from __future__ import annotations

from envs.registry import EnvEntry
from marl.options import LAYOUT, MAX_CYCLES, Option

OPTIONS = (
    LAYOUT,
    Option("--hiders", "n_hiders", "hider team size"),
    Option("--seekers", "n_seekers", "seeker team size"),
    Option("--boxes", "n_boxes", "movable boxes"),
    MAX_CYCLES,
    Option("--prep-fraction", "prep_fraction", "share of the episode seekers are frozen"),
    Option("--rays", "n_rays", "range-finder rays per agent"),
)

ENTRIES = (
    # `marl train hide_and_seek` is v1, the game where forts can emerge; v0 stays for its old runs.
    EnvEntry(
        name="hide_and_seek",
        module="envs.hide_and_seek_v1",
        config="envs.hide_and_seek.config:HideAndSeekConfig",
        report="envs.hide_and_seek.report",
        options=(*OPTIONS, Option("--random-doors", "random_doors", "redraw the room's doors (1 or 2) at every reset")),
    ),
    # v2: v1 tuned for learnability (a longer preparation), the emergence benchmark's second design.
    EnvEntry(
        name="hide_and_seek_v2",
        module="envs.hide_and_seek_v2",
        config="envs.hide_and_seek.config:HideAndSeekV2Config",
        report="envs.hide_and_seek.report",
        options=(*OPTIONS, Option("--random-doors", "random_doors", "redraw the room's doors (1 or 2) at every reset")),
    ),
    EnvEntry(
        name="hide_and_seek_v0",
        module="envs.hide_and_seek_v0",
        config="envs.hide_and_seek.config:HideAndSeekV0Config",
        report="envs.hide_and_seek.report",
        options=OPTIONS,
    ),
)
