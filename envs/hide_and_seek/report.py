"""How the ``marl`` command reads and judges ``hide_and_seek_v0`` episodes (the registry's ``report``).

Figures per match-up (hiders' policy vs seekers' policy): the hidden fraction of the
play phase, box movement during preparation, grabs and locks per team, all from the
env's final infos; trained agents play each team against random opponents and each other.
"""

from __future__ import annotations

import numpy as np

from marl.evaluate import TeamPolicy, markdown_table

#: The headline figure of an episode: (key, axis label).
HEADLINE = ("hidden_fraction", "hidden fraction")


def headline(final_infos: list[dict]) -> float:
    """The share of play-phase steps in which no hider was seen (the same in every agent's info)."""
    return float(final_infos[0]["hidden_fraction"])


def matchups(trained, trained_name: str, random, env) -> dict:
    """Trained and random policies on each team, every combination."""
    hiders = [a for a in env.possible_agents if a.startswith("hider")]

    def mix(hider_policy, seeker_policy):
        return TeamPolicy({a: hider_policy if a in hiders else seeker_policy for a in env.possible_agents})

    return {
        "trained vs trained": mix(trained, trained),
        "trained hiders vs random seekers": mix(trained, random),
        "random hiders vs trained seekers": mix(random, trained),
        "random vs random": mix(random, random),
    }


def summarise(records: list[dict]) -> dict:
    def team_total(key: str, team: str) -> float:
        return float(np.mean([next(iter(r["final_infos"].values()))[key][team] for r in records]))

    first = [next(iter(r["final_infos"].values())) for r in records]
    return {
        "episodes": len(records),
        "hidden_fraction": float(np.mean([f["hidden_fraction"] for f in first])),
        "box_movement_prep": float(np.mean([f["box_movement_prep"] for f in first])),
        "grabs_hider": team_total("grabs", "hider"),
        "grabs_seeker": team_total("grabs", "seeker"),
        "locks_hider": team_total("locks", "hider"),
        "locks_seeker": team_total("locks", "seeker"),
    }


def references(env_kwargs: dict) -> dict:
    """No exact yardstick for a two-team game."""
    return {}


def table(rows: dict[str, dict], references: dict) -> str:
    header = ["hiders vs seekers", "hidden fraction", "box movement in prep (m)", "grabs H/S", "locks H/S"]
    table = [
        [name, s["hidden_fraction"], s["box_movement_prep"], f"{s['grabs_hider']:.1f}/{s['grabs_seeker']:.1f}", f"{s['locks_hider']:.1f}/{s['locks_seeker']:.1f}"]
        for name, s in rows.items()
    ]
    return markdown_table(header, table)


def curve_references(evaluation: dict) -> dict[str, float]:
    return {}
