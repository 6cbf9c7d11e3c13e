"""How the ``marl`` command reads and judges hide-and-seek episodes (the registry's ``report``).

Figures per match-up (hiders' policy vs seekers' policy), each a mean over episodes with
its standard error: the hidden fraction of the play phase, the fort rate (episodes whose
room was a fort at the end of preparation), the seekers' chase share, box movement during
preparation, grabs and locks per team, the hiders' return. Trained agents play each team
against random play, each other and every scripted opponent the app passes in
(``opponents``: :func:`policies.registry.opponents`; the env never imports policies).
Evaluation is stochastic (``EVAL_DETERMINISTIC``) over :data:`EVAL_EPISODES` episodes:
a deterministic policy in a zero-sum game is exploitable and its one trajectory per seed says little.
"""

from __future__ import annotations

import math

import numpy as np

from marl.evaluate import TeamPolicy, markdown_table

#: The headline figure of an episode: (key, axis label).
HEADLINE = ("hidden_fraction", "hidden fraction")
#: Episodes per match-up that ``marl eval`` plays by default, and how.
EVAL_EPISODES = 100
EVAL_DETERMINISTIC = False
#: The progress bar's figures and the learning curve's panels (the team-averaged return is 0 by construction).
PROGRESS = ("hider_return", "hidden_fraction", "fort")
CURVE_PANELS = (
    ("hider_return", "hiders' return"),
    ("hidden_fraction", "hidden fraction"),
    ("fort", "fort (end of preparation)"),
    ("locks_hider", "locks by hiders"),
)
TRAINED, RANDOM = "trained", "random"


def headline(final_infos: list[dict]) -> float:
    """The share of play-phase steps in which no hider was seen (the same in every agent's info)."""
    return float(final_infos[0]["hidden_fraction"])


def curve_figures(final_infos: list[dict]) -> dict:
    """The figures a training curve records per episode beside the headline."""
    info = final_infos[0]
    return {
        "hider_return": float(info["team_return_hider"]),
        "fort": float(info["fort"]),
        "chase_share": float(info["chase_share"]),
        "box_movement_prep": float(info["box_movement_prep"]),
        "locks_hider": float(info["locks_hider"]),
        "grabs_hider": float(info["grabs_hider"]),
    }


def matchups(trained, trained_name: str, random, env, opponents: dict | None = None) -> dict:
    """Rows ``"HIDERS vs SEEKERS"``: trained and random on each team, every combination, then
    trained against every scripted opponent (``opponents``: name -> ``env -> policy`` with a ``team``)."""
    hiders = [a for a in env.possible_agents if a.startswith("hider")]

    def built(policy) -> bool:
        return not isinstance(policy, type) and hasattr(policy, "act")

    def mix(hider_policy, seeker_policy):
        if built(hider_policy) and built(seeker_policy):
            return TeamPolicy({a: hider_policy if a in hiders else seeker_policy for a in env.possible_agents})

        def make(play_env):  # scripted players are built from the env they play
            h = hider_policy if built(hider_policy) else hider_policy(play_env)
            s = seeker_policy if built(seeker_policy) else seeker_policy(play_env)
            return TeamPolicy({a: h if a in hiders else s for a in play_env.possible_agents})

        return make

    rows = {
        f"{TRAINED} vs {TRAINED}": mix(trained, trained),
        f"{TRAINED} vs {RANDOM}": mix(trained, random),
        f"{RANDOM} vs {TRAINED}": mix(random, trained),
        f"{RANDOM} vs {RANDOM}": mix(random, random),
    }
    for name, player in (opponents or {}).items():
        if player.team == "seeker":
            rows[f"{TRAINED} vs {name}"] = mix(trained, player)
        else:
            rows[f"{name} vs {TRAINED}"] = mix(player, trained)
    return rows


def _mean_se(values) -> tuple[float, float]:
    values = np.asarray(values, dtype=np.float64)
    se = float(values.std(ddof=1) / math.sqrt(len(values))) if len(values) > 1 else float("nan")
    return float(values.mean()), se


def summarise(records: list[dict]) -> dict:
    first = [next(iter(r["final_infos"].values())) for r in records]
    figures = {
        "hidden_fraction": [f["hidden_fraction"] for f in first],
        "fort_rate": [float(f.get("fort", False)) for f in first],
        "chase_share": [f.get("chase_share", 1.0 - f["hidden_fraction"]) for f in first],
        "box_movement_prep": [f["box_movement_prep"] for f in first],
        "grabs_hider": [f["grabs_hider"] for f in first],
        "grabs_seeker": [f["grabs_seeker"] for f in first],
        "locks_hider": [f["locks_hider"] for f in first],
        "locks_seeker": [f["locks_seeker"] for f in first],
        "hider_return": [f["team_return_hider"] for f in first if "team_return_hider" in f] or [float("nan")],
    }
    out = {"episodes": len(records)}
    for key, values in figures.items():
        out[key], out[f"{key}_se"] = _mean_se(values)
    return out


def references(env_kwargs: dict) -> dict:
    """No exact yardstick for a two-team game."""
    return {}


def table(rows: dict[str, dict], references: dict) -> str:
    header = ["hiders vs seekers", "hidden fraction", "fort rate", "chase share", "box movement in prep (m)", "grabs H/S", "locks H/S", "episodes"]
    table = [
        [
            name, f"{s['hidden_fraction']:.2f} ± {s['hidden_fraction_se']:.2f}", f"{s['fort_rate']:.2f} ± {s['fort_rate_se']:.2f}",
            f"{s['chase_share']:.2f}", s["box_movement_prep"], f"{s['grabs_hider']:.1f}/{s['grabs_seeker']:.1f}",
            f"{s['locks_hider']:.1f}/{s['locks_seeker']:.1f}", s["episodes"],
        ]
        for name, s in rows.items()
    ]  # fmt: skip
    return markdown_table(header, table) + "\n\n(mean ± standard error over episodes; stochastic play)"


def as_json(rows: dict[str, dict]) -> dict:
    """``{"matchups": [{"hiders": .., "seekers": .., "hidden_fraction": .., "hidden_fraction_se": .., "fort_rate": .., ...}]}``."""
    matchups = []
    for name, s in rows.items():
        hiders, _, seekers = name.partition(" vs ")
        matchups.append({"hiders": hiders, "seekers": seekers, **s})
    return {"matchups": matchups}


def curve_references(evaluation: dict) -> dict[str, float]:
    return {}
