"""What plays hide-and-seek (v0, v1 and v2) besides the generic learners (see :mod:`policies.players`)."""

from __future__ import annotations

from policies.hide_and_seek.encoder import HideAndSeekStateEncoder
from policies.hide_and_seek.scripted import ChasingSeekers, FortBuildingHiders, HidingHiders, RaidingAroundBoxes, RaidingSeekers
from policies.players import EnvPlayers

PLAYERS = EnvPlayers(
    envs=("hide_and_seek_v0", "hide_and_seek_v1", "hide_and_seek_v2"),
    encoder=HideAndSeekStateEncoder,
    # The scripted team players (reference opponents), by short name; each plays one team (its ``team``).
    opponents={
        "chasing": ChasingSeekers,
        "raiding": RaidingSeekers,
        "raiding-around-boxes": RaidingAroundBoxes,
        "hiding": HidingHiders,
        "fort-building": FortBuildingHiders,
    },
    # Policies saved before the hide-and-seek players moved into this package pickled these paths.
    moved_modules={
        f"policies.{name}": f"policies.hide_and_seek.{name}"
        for name in ("scripted", "plank_handling", "plank_carrying", "box_paths", "selfplay", "opponent_pool", "team_networks", "imitation")
    },
)
