"""The run folder of the emergence benchmark (:mod:`benchmarks.emergence`): curves with the
phases marked, the evaluation table, a GIF per phase end (one per checkpoint: see
:func:`phase_gifs`), and the scripted players' table.

Kept apart from the training loop so the report can be redone from a training folder
(``python benchmarks/emergence.py --report-only``).
"""

from __future__ import annotations

import shutil
from dataclasses import asdict, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from tqdm import tqdm

from envs.hide_and_seek.config import SPAWN_KNOBS
from marl import render as rendering
from marl.evaluate import TeamPolicy, run_episodes
from marl.files import read_json, write_atomic, write_json, write_text
from marl.runs import RunDir
from policies.hide_and_seek.opponent_pool import LEARNER, PAST, RANDOM
from policies.ppo import SharedPPO
from policies.random_policy import RandomPolicy
from policies.registry import opponents
from policies.training import TrainSpec

#: Curve panels: (record key, label).
PANELS = (
    ("hidden_fraction", "hidden fraction"),
    ("fort", "fort rate (end of prep)"),
    ("chase_share", "chase share"),
    ("box_movement_prep", "box movement in prep (m)"),
    ("locks_hider", "locks by hiders"),
    ("hider_return", "hiders' return"),
    ("box_at_door_probability", "curriculum: P(box at door)"),
    ("hider_room_probability", "curriculum: P(hiders start in room)"),
    ("box_door_distance", "curriculum: door-start distance (m)"),
    ("hider_behind_box_probability", "curriculum: P(hider behind plank)"),
    ("fort_bonus", "curriculum: fort bonus"),
    ("door_shaping", "curriculum: door shaping"),
)


def chunk_agent_steps(chunk: Path) -> int:
    """The agent-steps a training folder's checkpoint ``policy_<agent-steps>.zip`` was saved at."""
    return int(chunk.stem.split("_")[1])


def checkpoints(work: Path) -> list[Path]:
    """The training folder ``work``'s checkpoints (``chunks/policy_*.zip``), oldest first."""
    return sorted((Path(work) / "chunks").glob("policy_*.zip"), key=chunk_agent_steps)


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


def learner_episodes(records: list[dict]) -> list[dict]:
    """The episodes whose hiders were the learner's (all but the opponent pool's)."""
    return [r for r in records if r.get("hider_opponent", LEARNER) == LEARNER]


def split(records: list[dict]) -> dict[str, list[dict]]:
    """The episodes of the curriculum's arenas, of the default-game arenas, and of the opponent
    pool's arenas by their hiders (a run's records say which, ``curriculum_arena`` and
    ``hider_opponent``; records without them are the curriculum's, the learner's)."""
    learner = learner_episodes(records)
    groups = {"curriculum arenas": [r for r in learner if r.get("curriculum_arena", True)],
              "default-game arenas": [r for r in learner if not r.get("curriculum_arena", True)]}  # fmt: skip
    for opponent, name in POOL_GROUPS.items():
        groups[name] = [r for r in records if r.get("hider_opponent") == opponent]
    return {name: group for name, group in groups.items() if group}


def phases(records: list[dict], window: int) -> dict[str, int]:
    """Phase ends (agent-steps), read off the smoothed curves (see :mod:`benchmarks.emergence`): chasing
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
        point = {key: float(np.mean([r[key] for r in group])) for key in group[0] if key not in ("agent_steps", "hider_opponent")}
        out.append({"agent_steps": group[-1]["agent_steps"], "episodes": len(group), **point})
    return out


def plot_curves(path: Path, records: list[dict], marks: dict[str, int], window: int) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = split(records)
    colours = {"curriculum arenas": "#204a87", "default-game arenas": "#ce5c00", POOL_GROUPS[RANDOM]: "#4e9a06", POOL_GROUPS[PAST]: "#75507b"}
    fig, axes = plt.subplots(len(PANELS), 1, figsize=(8, 1.9 * len(PANELS)), sharex=True)
    # Each group smoothed over its share of the window, so both lines span the same stretch of training.
    windows = {name: max(1, window * len(group) // len(records)) for name, group in groups.items()}
    for ax, (key, label) in zip(axes, PANELS):
        for name, group in groups.items():
            xs, ys = [r["agent_steps"] for r in group], [r.get(key, np.nan) for r in group]
            ax.plot(xs, smooth(ys, windows[name]), color=colours[name], lw=1.8, label=f"{name} (mean of {windows[name]} episodes)")
        for name, step in marks.items():
            ax.axvline(step, color="#cc0000" if name != "final" else "#555555", ls="--", lw=1.0)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    for name, step in marks.items():
        axes[0].annotate(f"end of {name}", (step, 1.0), xycoords=("data", "axes fraction"), fontsize=7, rotation=90, va="top", ha="right")
    axes[0].legend(loc="lower right", fontsize=7)
    axes[-1].set_xlabel("agent-steps")
    axes[0].set_title("PPO self-play on hide_and_seek_v1 (quadrant, 2 v 2, 2 planks)")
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
        for name, step in marks.items():
            ax.axvline(step, color="#cc0000" if name != "final" else "#555555", ls=":", lw=1.0)
        ax.set_ylim(-0.02, 1.02)
        ax.set_ylabel(FIGURE_LABELS[key], fontsize=8)
        ax.set_title(label, fontsize=9, loc="left")
        ax.legend(loc="upper right", fontsize=7)
        ax.grid(alpha=0.3)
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


def write(args, config, env_fn, env_kwargs: dict) -> None:
    work, out = Path(args.work), RunDir(Path(args.out))
    out.root.mkdir(parents=True, exist_ok=True)
    progress = read_json(work / "progress.json", "progress")
    records = progress["curve"]
    chunks = checkpoints(work)
    window = smoothing_window(records)
    curve_bin = max(CURVE_BIN, -(-len(records) // CURVE_POINTS))
    marks = phases(records, window)
    spec = TrainSpec(env="hide_and_seek", env_kwargs=dict(env_kwargs), algo="ppo", seed=args.seed, steps=progress["agent_steps"],
                     eval_episodes=args.eval_episodes, gif_steps=80)  # fmt: skip
    shutil.copyfile(chunks[-1], out.policy)
    write_json(out.run_json, {"spec": asdict(spec), "selfplay": progress["configs"][-1]["selfplay"] if progress.get("configs") else asdict(config),
                              "selfplay_history": progress.get("configs", []),
                              "created": datetime.now(timezone.utc).isoformat(),
                              "note": "trained by benchmarks/emergence.py (policies.hide_and_seek.selfplay); marl eval reads it"})  # fmt: skip
    plot_curves(out.root / "curves.png", records, marks, window)

    def checkpoint_at(step: int) -> Path:
        return min(chunks, key=lambda p: abs(chunk_agent_steps(p) - step))

    picks = {name: checkpoint_at(step) for name, step in marks.items()}
    gifs = phase_gifs(picks)
    for name, entry in gifs.items():
        if "shared_with" in entry:
            # No file of its own: one left by an earlier report into this folder would contradict the metrics.
            (out.root / f"phase_{name}.gif").unlink(missing_ok=True)
        else:
            gif(SharedPPO.load(picks[name]), lambda **kw: env_fn(**kw), out.root / entry["gif"], 20_000 + args.seed)
    # The same match-ups where the game is easier for a fort: hiders starting in their room, and
    # the start the curriculum had reached when training ended (its knobs but the reward bonus).
    last = next((r for r in reversed(records) if r.get("curriculum_arena", True)), records[-1])
    reached = {k: last[k] for k in SPAWN_KNOBS if k in last}
    evaluation = write_evaluations(out.root, spec, SharedPPO.load(out.policy), args.eval_episodes, reached)
    write_targets(out.root, chunks, env_fn, args.target_episodes, args.target_checkpoints, 30_000 + args.seed, marks)
    scripted = write_scripted(out.root, env_fn, args.scripted_episodes)
    # The opponent pool's episodes (their hiders were not the learner's) binned apart.
    groups = split(records)
    pools = {opponent: groups[name] for opponent, name in POOL_GROUPS.items() if name in groups}
    write_json(out.metrics, {
        "agent_steps": progress["agent_steps"], "train_seconds": progress.get("train_seconds"),
        "agent_steps_per_second": progress["agent_steps"] / progress["train_seconds"] if progress.get("train_seconds") else None,
        "phases": marks, "phase_gifs": gifs, "smoothing_window": window,
        "curve_bin": curve_bin, "curve": binned(learner_episodes(records), curve_bin),
        **({"pool_curves": {opponent: binned(group, curve_bin) for opponent, group in pools.items()}} if pools else {}),
        "evaluation": {k: v for k, v in evaluation.items() if k != "table"},
    })  # fmt: skip
    print(evaluation["table"])
    print(scripted_markdown(scripted))


def write_evaluations(root: Path, spec: TrainSpec, policy, episodes: int, reached: dict) -> dict:
    """``policy``'s evaluation (``marl eval``'s match-ups, ``episodes`` each) into ``root``:
    ``evaluation.md`` / ``.json`` on ``spec``'s game, ``evaluation_hiders_in_room.*`` with the
    hiders spawned in their room and ``evaluation_curriculum_end.*`` at ``reached`` (the spawn
    knobs where the curriculum stood); returns the first evaluation."""
    from marl.app.training import evaluate_run
    from envs.hide_and_seek import report

    evaluation = evaluate_run(spec, policy, episodes)
    write_text(root / "evaluation.md", evaluation["table"] + "\n")
    write_json(root / "evaluation.json", report.as_json(evaluation["rows"]))
    for name, extra in {"hiders_in_room": {"hider_spawn": "room"}, "curriculum_end": reached}.items():
        variant = evaluate_run(replace(spec, env_kwargs={**spec.env_kwargs, **extra}), policy, episodes)
        write_text(root / f"evaluation_{name}.md", f"env: {extra}\n\n" + variant["table"] + "\n")
        write_json(root / f"evaluation_{name}.json", {"env_kwargs": extra, **report.as_json(variant["rows"])})
    return evaluation


def write_targets(root: Path, chunks: list[Path], env_fn, episodes: int, count: int, seed: int, marks: dict) -> list[dict]:
    """The targets over training (:func:`target_curve` of ``chunks``) into ``root``: ``targets.json``,
    ``targets.md`` and ``targets.png`` (``marks``: the phase ends drawn on it)."""
    points = target_curve(chunks, env_fn, episodes, count, seed)
    plot_targets(root / "targets.png", points, marks)
    write_json(root / "targets.json", {"episodes": episodes, "targets": [dict(zip(("label", "matchup", "figure", "bound", "sense"), t)) for t in TARGETS],
                                       "checkpoints": points})  # fmt: skip
    write_text(root / "targets.md", targets_markdown(points, episodes) + "\n")
    return points


def reevaluate(args, env_fn) -> None:
    """Evaluate the run folder ``args.out`` again as the code stands (after a scripted opponent
    was added, say), leaving training's curves and GIFs as they are: its evaluations (the same
    variants, the curriculum's end read back from ``evaluation_curriculum_end.json``) and the
    evaluation in ``metrics.json``; and, where ``args.work`` still holds the run's checkpoints
    (its ``progress.json`` at the folder's agent-steps), the targets over training."""
    from marl.app.training import load_run

    out = RunDir(Path(args.out))
    spec, policy = load_run(out.root)
    reached = read_json(out.root / "evaluation_curriculum_end.json", "evaluation_curriculum_end")["env_kwargs"]
    evaluation = write_evaluations(out.root, spec, policy, args.eval_episodes, reached)
    if out.metrics.is_file():  # a report cut short after its targets has none
        metrics = read_json(out.metrics, "metrics")
        write_json(out.metrics, {**metrics, "evaluation": {k: v for k, v in evaluation.items() if k != "table"}})
    work = Path(args.work)
    progress = read_json(work / "progress.json", "progress") if (work / "progress.json").is_file() else None
    if progress is not None and progress["agent_steps"] == spec.steps:
        records = progress["curve"]
        marks = phases(records, smoothing_window(records))
        write_targets(out.root, checkpoints(work), env_fn, args.target_episodes, args.target_checkpoints, 30_000 + spec.seed, marks)
    else:
        print(f"targets over training left as they are: {work} does not hold this run's checkpoints")
    print(evaluation["table"])


def write_scripted(root: Path, env_fn, episodes: int) -> dict:
    """The scripted players' tables into ``root``: ``scripted.json`` / ``.md`` (the env's own
    spawns) and ``scripted_hiders_in_room.json`` / ``.md`` (``hider_spawn="room"``, v0's start);
    returns the first."""
    tables = {}
    for name, extra in (("scripted", {}), ("scripted_hiders_in_room", {"hider_spawn": "room"})):
        table = scripted_table(lambda extra=extra, **kw: env_fn(**extra, **kw), episodes)
        write_json(root / f"{name}.json", table)
        write_text(root / f"{name}.md", scripted_markdown(table) + "\n")
        tables[name] = table
    return tables["scripted"]
