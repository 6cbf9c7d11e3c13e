"""The emergence recipe's training and its reading: PPO self-play on hide_and_seek_v1 (the recipe of
:mod:`policies.hide_and_seek.selfplay`), trained in chunks into a training folder that a second run
continues, and the curve, phases, targets and GIFs read off that folder.

A training folder (``work``) holds ``chunks/policy_<agent-steps>.zip`` (a checkpoint per chunk),
``progress.json`` (the curve: one record per training episode; the curriculum's clock; every recipe
the folder ran with; the opponent pool's snapshot files and the agent-step of its next snapshot),
``pool/`` (those snapshots) and ``tb/`` (TensorBoard). :func:`train` continues from the last
checkpoint, the pool's snapshots and the schedules' clocks as they were saved.

Reading the curve: :func:`phases` (the phase ends, off the smoothed curves: *chasing* ends where
the hidden fraction is lowest; *shelter* where the fort rate, or with no fort the hidden fraction,
peaks after it; *final* is the last checkpoint), :func:`plot_curves`, :func:`binned`; the targets
over training (:data:`TARGETS`, :func:`target_curve`, :func:`plot_targets`); one GIF per phase end
(:func:`phase_gifs`, :func:`gif`); and the scripted players' table (:func:`scripted_table`), the
game's own check that it ranks strategies right.

``benchmarks/experiments/emergence.py`` is the benchmark built on it: one command that trains and
writes a run folder ``marl eval`` reads.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from datetime import datetime
from pathlib import Path

import numpy as np
from marl.progress import tqdm

from marl import render as rendering
from marl.evaluate import TeamPolicy, run_episodes
from marl.files import read_json, write_atomic, write_json
from policies.hide_and_seek.opponent_pool import LEARNER, PAST, RANDOM
from policies.hide_and_seek.ladder import Ladder, Rung
from policies.hide_and_seek.schedules import schedules
from policies.hide_and_seek.selfplay import SelfPlayConfig, base_envs, hider_pool, seeker_pool, selfplay_model
from policies.ppo import SharedPPO
from policies.random_policy import RandomPolicy
from policies.registry import opponents


def default_env(**kwargs):
    """hide_and_seek_v1's parallel env with its defaults (the quadrant, 2 v 2, 2 planks, 80 steps), ``kwargs`` on top."""
    from envs import hide_and_seek_v1

    return hide_and_seek_v1.parallel_env(**kwargs)


#: Curve panels: (record key, label).
PANELS = (
    ("hidden_fraction", "hidden fraction"),
    ("fort", "fort rate (end of prep)"),
    ("chase_share", "chase share"),
    ("box_movement_prep", "box movement in prep (m)"),
    ("locks_hider", "locks by hiders"),
    ("grabs_hider", "grabs by hiders"),
    ("locks_seeker", "locks by seekers"),
    ("grabs_seeker", "grabs by seekers"),
    ("hider_return", "hiders' return"),
    ("rung", "ladder rung (second design)"),
    ("box_at_door_probability", "curriculum: P(box at door)"),
    ("hider_room_probability", "curriculum: P(hiders start in room)"),
    ("box_door_distance", "curriculum: door-start distance (m)"),
    ("hider_behind_box_probability", "curriculum: P(hider behind plank)"),
    ("fort_bonus", "curriculum: fort bonus"),
    ("door_shaping", "curriculum: door shaping"),
    ("room_shaping", "curriculum: room shaping"),
)


def chunk_agent_steps(chunk: Path) -> int:
    """The agent-steps a training folder's checkpoint ``policy_<agent-steps>.zip`` was saved at."""
    return int(chunk.stem.split("_")[1])


def checkpoints(work: Path) -> list[Path]:
    """The training folder ``work``'s checkpoints (``chunks/policy_*.zip``), oldest first."""
    return sorted((Path(work) / "chunks").glob("policy_*.zip"), key=chunk_agent_steps)




def train(work: Path | str, config: SelfPlayConfig, env_fn=default_env, steps: int = 70_000_000, chunk: int = 1_000_000,
          seed: int = 0, minutes: float = math.inf):
    """Train the recipe ``config`` on ``env_fn()`` arenas (or continue the training in ``work``) until
    ``steps`` agent-steps (the schedules' length) or ``minutes`` of wall time. A checkpoint per
    ``chunk`` agent-steps (``chunks/policy_<agent-steps>.zip``, then ``progress.json``: the curve, the
    curriculum's clock, the recipes and, with an opponent pool, its snapshots' files in ``pool/`` and
    the next snapshot's agent-step, all read back on a resume). Returns the trained SB3 model."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    work = Path(work)
    chunks = work / "chunks"
    chunks.mkdir(parents=True, exist_ok=True)
    progress = work / "progress.json"
    saved = read_json(progress, "progress") if progress.exists() else {"curve": [], "train_seconds": 0.0}
    records: list = saved["curve"]
    # Every recipe this training folder has run with, from the agent-step it took over (a resume
    # may change the recipe, e.g. its default_game_share; the benchmark keeps them in run.json).
    configs: list = saved.get("configs", [])
    if not configs or configs[-1]["selfplay"] != asdict(config):
        configs.append({"from_agent_steps": saved.get("agent_steps", 0), "selfplay": asdict(config)})
    model, vec = selfplay_model(env_fn, config, seed=seed, tensorboard_log=str(work / "tb"))
    latest = checkpoints(work)
    if latest:
        model = PPO.load(latest[-1], env=vec, device="cpu")
        model.tensorboard_log = str(work / "tb")
    pool, pool_folder, saved_pool = hider_pool(vec), work / "pool", saved.get("pool", {})
    if latest and pool is not None:
        pool.load(pool_folder, saved_pool.get("snapshots", []), model)
    seekers, saved_seekers = seeker_pool(vec), saved.get("seeker_pool", {})
    if latest and seekers is not None:
        seekers.load(pool_folder, saved_seekers.get("snapshots", []), model)
    ladder = Ladder.from_state(saved["ladder"]) if latest and saved.get("ladder") else None
    if ladder is not None and not config.ladder:
        raise ValueError("ladder: this training folder trained on a ladder of rungs; allowed: a resume whose recipe has one too "
                         "(config.ladder, e.g. the saved rungs of progress.json), not None")  # fmt: skip
    if ladder is not None:  # the recipe's rungs and gate (the saved ones unless it changed them on resume)
        ladder = ladder.with_rungs([Rung.from_json(r) for r in config.ladder], *config.ladder_gate)
    records = [r for r in records if r["agent_steps"] <= model.num_timesteps]
    envs = base_envs(vec)
    t0 = time.perf_counter()
    bar = tqdm(total=steps, initial=model.num_timesteps, unit="agent-step", desc="self-play", mininterval=30)
    callback = schedules(config, steps, records, bar, envs, clock=saved.get("curriculum_clock", 0),
                         next_snapshot=(saved_pool or saved_seekers).get("next_snapshot") if latest else None, ladder=ladder,
                         cpu_seconds=saved.get("train_cpu_seconds", 0.0))  # fmt: skip
    cpu0 = time.process_time()
    while model.num_timesteps < steps and time.perf_counter() - t0 < 60 * minutes:
        model.learn(min(chunk, steps - model.num_timesteps), callback=callback, reset_num_timesteps=False, tb_log_name="ppo")
        model.save(chunks / f"policy_{model.num_timesteps}.zip")
        elapsed = time.perf_counter() - t0
        pooled = {"pool": {"snapshots": pool.save(pool_folder), "next_snapshot": callback.next_snapshot}} if pool is not None else {}
        if seekers is not None:  # its snapshots are the learner's too: the same files, named by agent-steps
            pooled["seeker_pool"] = {"snapshots": seekers.save(pool_folder), "next_snapshot": callback.next_snapshot}
        if callback.ladder is not None:
            pooled["ladder"] = callback.ladder.state()
        write_json(progress, {"agent_steps": model.num_timesteps, "curriculum_clock": callback.clock, "configs": configs,
                              "curve": records, "train_seconds": saved["train_seconds"] + elapsed,
                              "train_cpu_seconds": saved.get("train_cpu_seconds", 0.0) + time.process_time() - cpu0, **pooled})  # fmt: skip
        print(f"[{datetime.now():%H:%M:%S}] {model.num_timesteps:,} agent-steps, {elapsed / 60:.1f} min", flush=True)
    bar.close()
    return model

def smoothing_window(records: list[dict]) -> int:
    """Episodes per point of the smoothed curves the phases are read off (a 200th of the run, at least 10)."""
    return max(10, len(records) // 200)


def smooth(values, window: int) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if len(values) < 2:
        return values
    window = max(1, min(window, len(values)))
    kernel = np.ones(window) / window
    padded = np.concatenate([np.full(window - 1, values[0]), values])
    return np.convolve(padded, kernel, mode="valid")


#: The opponent pool's arenas (:mod:`policies.hide_and_seek.opponent_pool`) by who played their hiders.
POOL_GROUPS = {RANDOM: "pool arenas: random hiders", PAST: "pool arenas: past hiders"}
#: The seekers' pool arenas (past seekers and scripted raiders against the learner's hiders, on the curriculum).
SEEKER_POOL_GROUP = "pool arenas: past and scripted seekers"


def learner_episodes(records: list[dict]) -> list[dict]:
    """The episodes whose hiders were the learner's (all but the opponent pool's)."""
    return [r for r in records if r.get("hider_opponent", LEARNER) == LEARNER]


def split(records: list[dict]) -> dict[str, list[dict]]:
    """The episodes of the curriculum's arenas, of the seekers' pool arenas, of the default-game arenas, and of the opponent
    pool's arenas by their hiders (a run's records say which, ``curriculum_arena`` and
    ``hider_opponent``; records without them are the curriculum's, the learner's)."""
    learner = learner_episodes(records)
    pooled = [r for r in learner if r.get("seeker_opponent", LEARNER) != LEARNER]
    learner = [r for r in learner if r.get("seeker_opponent", LEARNER) == LEARNER]
    groups = {"curriculum arenas": [r for r in learner if r.get("curriculum_arena", True)],
              SEEKER_POOL_GROUP: pooled,
              "default-game arenas": [r for r in learner if not r.get("curriculum_arena", True)]}  # fmt: skip
    for opponent, name in POOL_GROUPS.items():
        groups[name] = [r for r in records if r.get("hider_opponent") == opponent]
    return {name: group for name, group in groups.items() if group}


def phases(records: list[dict], window: int) -> dict[str, int]:
    """Phase ends (agent-steps), read off the smoothed curves (see the module docstring): chasing
    on the opponent pool's random-hider episodes when the run had them, else on the default game's
    episodes when it had default-game arenas, else on all; shelter on the curriculum's episodes after it."""
    groups = split(records)
    # Phase 1 is the seekers against hiders who do not learn: the pool's random hiders where it had them.
    game = groups.get(POOL_GROUPS[RANDOM], groups.get("default-game arenas", records))
    hidden = smooth([r["hidden_fraction"] for r in game], window)
    chasing = int(game[int(np.argmin(hidden))]["agent_steps"])
    shelter_group = [r for r in groups.get("curriculum arenas", records) if r["agent_steps"] >= chasing] or records[-1:]
    fort = smooth([r["fort"] for r in shelter_group], window)
    if fort.max() > 0.05:
        shelter = shelter_group[int(np.argmax(fort))]["agent_steps"]
    else:
        shelter = shelter_group[int(np.argmax(smooth([r["hidden_fraction"] for r in shelter_group], window)))]["agent_steps"]
    return {"chasing": chasing, "shelter": int(shelter), "final": int(records[-1]["agent_steps"])}


#: Episodes averaged into each point of the committed curve, at least (the full curve stays in the
#: training folder); a long run's bins grow so that the curve has at most CURVE_POINTS points.
CURVE_BIN, CURVE_POINTS = 20, 2000


def binned(records: list[dict], size: int) -> list[dict]:
    """Means over consecutive groups of ``size`` episodes (agent-steps: the group's last)."""
    out = []
    for start in range(0, len(records), size):
        group = records[start : start + size]
        point = {key: float(np.mean([r[key] for r in group])) for key in group[0]
                 if key != "agent_steps" and not isinstance(group[0][key], str)}  # not the opponents' names
        out.append({"agent_steps": group[-1]["agent_steps"], "episodes": len(group), **point})
    return out


def mark_phases(axes, marks: dict[str, int], linestyle: str) -> None:
    """The phase ends (``marks``: name -> agent-steps) as vertical lines on every panel, each named
    on the top one ("end of chasing", ...): red, the last checkpoint's grey ("final checkpoint")."""
    for ax in axes:
        for name, step in marks.items():
            ax.axvline(step, color="#cc0000" if name != "final" else "#555555", ls=linestyle, lw=1.0)
    names: dict[int, list[str]] = {}  # marks at the same agent-step share one label
    for name, step in marks.items():
        names.setdefault(step, []).append("final checkpoint" if name == "final" else f"end of {name}")
    for step, labels in names.items():
        axes[0].annotate(", ".join(labels), (step, 0.97), xycoords=("data", "axes fraction"), xytext=(-2, 0), textcoords="offset points",
                         fontsize=7, va="top", ha="right", bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8})  # fmt: skip


def plot_curves(path: Path, records: list[dict], marks: dict[str, int], window: int, env_name: str = "hide_and_seek_v1") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = split(records)
    colours = {"curriculum arenas": "#204a87", "default-game arenas": "#ce5c00", POOL_GROUPS[RANDOM]: "#4e9a06", POOL_GROUPS[PAST]: "#75507b",
               SEEKER_POOL_GROUP: "#c4a000"}
    fig, axes = plt.subplots(len(PANELS), 1, figsize=(8, 1.9 * len(PANELS)), sharex=True)
    # Each group smoothed over its share of the window, so both lines span the same stretch of training.
    windows = {name: max(1, window * len(group) // len(records)) for name, group in groups.items()}
    for ax, (key, label) in zip(axes, PANELS):
        for name, group in groups.items():
            xs, ys = [r["agent_steps"] for r in group], [r.get(key, np.nan) for r in group]
            ax.plot(xs, smooth(ys, windows[name]), color=colours[name], lw=1.8, label=f"{name} (mean of {windows[name]} episodes)")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    mark_phases(axes, marks, "--")
    axes[0].legend(loc="lower right", fontsize=7)
    axes[-1].set_xlabel("agent-steps")
    axes[0].set_title(f"PPO self-play on {env_name} (quadrant, 2 v 2, 2 planks)")
    fig.tight_layout()
    try:
        return write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=100))
    finally:
        plt.close(fig)


#: The issue's targets, each read off one match-up on the default game: (name, match-up, figure,
#: the target's bound, "<=" or ">="). Phase 1: trained seekers hold random hiders down; phase 2:
#: forts against the trained seekers, and trained hiders hidden from the room raiders.
TARGETS = (
    ("phase 1: random hiders vs the trained seekers", "random vs trained", "hidden_fraction", 0.3, "<="),
    ("phase 2: trained vs trained", "trained vs trained", "fort_rate", 0.5, ">="),
    ("phase 2: the trained hiders vs the raiders", "trained vs raiding", "hidden_fraction", 0.7, ">="),
    # Not the issue's: the raiders above follow the plan, which knows no boxes, so a plank in their
    # way stops them; these go round the boxes as they stand (policies.hide_and_seek.box_paths).
    ("phase 2: the trained hiders vs the raiders that go round boxes", "trained vs raiding-around-boxes", "hidden_fraction", 0.7, ">="),
)
FIGURE_LABELS = {"hidden_fraction": "hidden fraction", "fort_rate": "fort rate"}


def spread(chunks: list[Path], count: int) -> list[Path]:
    """``count`` checkpoints evenly spread over ``chunks`` (in training order), the last always among them."""
    if count >= len(chunks):
        return list(chunks)
    picks = np.linspace(0, len(chunks) - 1, count).round().astype(int)
    return [chunks[k] for k in dict.fromkeys(picks.tolist())]


def target_curve(chunks: list[Path], env_fn, episodes: int, count: int, seed: int) -> list[dict]:
    """The targets over training: every checkpoint of :func:`spread` in each TARGETS match-up,
    ``episodes`` stochastic episodes on the default game (the same seeds at every checkpoint,
    so the points differ by the policy alone); one dict per checkpoint (agent-steps, and per
    match-up its summary from the env's report)."""
    import torch

    from envs.hide_and_seek import report

    probe = env_fn()
    players = opponents(probe)
    points = []
    for chunk in tqdm(spread(chunks, count), desc="targets over training"):
        policy = SharedPPO.load(chunk)
        rows = report.matchups(policy, report.TRAINED, RandomPolicy(probe, seed=seed), probe, opponents=players)
        point = {"agent_steps": chunk_agent_steps(chunk)}
        for matchup in dict.fromkeys(m for _, m, *_ in TARGETS):
            torch.manual_seed(seed)
            point[matchup] = report.summarise(run_episodes(rows[matchup], env_fn, episodes, seed, deterministic=False))
        points.append(point)
    return points


def plot_targets(path: Path, points: list[dict], marks: dict[str, int]) -> Path:
    """One panel per target: the figure at each checkpoint (± its standard error), the target's bound dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(TARGETS), 1, figsize=(8, 2.2 * len(TARGETS)), sharex=True)
    xs = [p["agent_steps"] for p in points]
    for ax, (label, matchup, key, bound, sense) in zip(axes, TARGETS):
        ys = [p[matchup][key] for p in points]
        ax.errorbar(xs, ys, yerr=[p[matchup][f"{key}_se"] for p in points], marker="o", ms=3, lw=1.5, color="#204a87", capsize=2)
        ax.axhline(bound, color="#4e9a06", ls="--", lw=1.0, label=f"target {sense} {bound}")
        ax.set_ylim(-0.02, 1.02)
        ax.set_ylabel(FIGURE_LABELS[key], fontsize=8)
        ax.set_title(label, fontsize=9, loc="left")
        ax.legend(loc="center right", fontsize=7)  # (the top right holds the phase ends' names)
        ax.grid(alpha=0.3)
    mark_phases(axes, marks, ":")
    axes[-1].set_xlabel("agent-steps (checkpoints; the default game, stochastic play)")
    fig.tight_layout()
    try:
        return write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=100))
    finally:
        plt.close(fig)


def targets_markdown(points: list[dict], episodes: int) -> str:
    header = "| agent-steps | " + " | ".join(f"{label}: {FIGURE_LABELS[key]}" for label, _, key, *_ in TARGETS) + " |"
    lines = [header, "|---" * (len(TARGETS) + 1) + "|"]
    for p in points:
        cells = [f"{p[m][k]:.2f} ± {p[m][f'{k}_se']:.2f}" for _, m, k, *_ in TARGETS]
        lines.append(f"| {p['agent_steps']:,} | " + " | ".join(cells) + " |")
    bounds = "; ".join(f"{m}: {FIGURE_LABELS[k]} {sense} {bound}" for _, m, k, bound, sense in TARGETS)
    return "\n".join(lines) + f"\n\n({episodes} stochastic episodes per cell, the same seeds at every checkpoint; targets: {bounds})"


def gif(policy, env_fn, path: Path, seed: int) -> Path:
    env = env_fn(render_mode="rgb_array")
    observations, _ = env.reset(seed=seed)
    frames = [env.render()]
    while env.agents:
        observations, *_ = env.step(policy.act(observations, deterministic=False))
        frames.append(env.render())
    env.close()
    return rendering.save_gif(frames[::2], path, fps=env.metadata["render_fps"] // 2)


def phase_gifs(picks: dict[str, Path]) -> dict[str, dict]:
    """Per phase (``picks``: the checkpoint each phase end shows, in phase order), the entry the
    metrics list: the checkpoint's agent-steps and the GIF file that plays it. One GIF per
    checkpoint: a phase whose checkpoint an earlier phase already shows (two marks nearest the
    same checkpoint) names that phase's GIF and ``shared_with`` it, instead of a second,
    identical file of its own."""
    entries, first = {}, {}
    for name, chunk in picks.items():
        owner = first.setdefault(chunk, name)
        entries[name] = {"agent_steps": chunk_agent_steps(chunk), "gif": f"phase_{owner}.gif"}
        if owner != name:
            entries[name]["shared_with"] = owner
    return entries


def scripted_table(env_fn, episodes: int, seed: int = 1000) -> dict:
    """The game's own check: every scripted hider team against every scripted seeker team (and random)."""
    probe = env_fn()
    players = opponents(probe)
    hiders = {"random": lambda e: RandomPolicy(e, 1), **{n: p for n, p in players.items() if p.team == "hider"}}
    seekers = {"random": lambda e: RandomPolicy(e, 2), **{n: p for n, p in players.items() if p.team == "seeker"}}
    rows = {}
    for hn, hf in hiders.items():
        for sn, sf in seekers.items():
            def make(e, hf=hf, sf=sf):
                h, s = hf(e), sf(e)
                return TeamPolicy({a: h if a.startswith("hider") else s for a in e.possible_agents})

            infos = [r["final_infos"]["hider_0"] for r in run_episodes(make, env_fn, episodes, seed, desc=f"{hn} vs {sn}")]
            hidden = np.array([i["hidden_fraction"] for i in infos])
            rows[f"{hn} vs {sn}"] = {
                "hiders": hn, "seekers": sn, "hidden_fraction": float(hidden.mean()),
                "hidden_fraction_se": float(hidden.std(ddof=1) / np.sqrt(len(hidden))),
                "fort_rate": float(np.mean([i["fort"] for i in infos])),
            }  # fmt: skip
    return {"episodes": episodes, "seed": seed, "rows": rows}


def scripted_markdown(table: dict) -> str:
    rows = table["rows"]
    hiders = list(dict.fromkeys(r["hiders"] for r in rows.values()))
    seekers = list(dict.fromkeys(r["seekers"] for r in rows.values()))
    lines = ["| hiders \\ seekers | " + " | ".join(seekers) + " |", "|---" * (len(seekers) + 1) + "|"]
    for h in hiders:
        cells = [f"{rows[f'{h} vs {s}']['hidden_fraction']:.2f} ± {rows[f'{h} vs {s}']['hidden_fraction_se']:.2f} (fort {rows[f'{h} vs {s}']['fort_rate']:.2f})" for s in seekers]
        lines.append(f"| {h} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
