"""Emergence benchmark: PPO self-play on hide_and_seek_v1's quadrant, with the phases marked.

One command (``python benchmarks/experiments/emergence.py``) trains the recipe of :mod:`policies.hide_and_seek.selfplay`
(one shared network, the team an observation feature, a critic that reads ``state()``,
entropy / learning-rate / door-curriculum schedules) for ``--steps`` agent-steps or
``--minutes`` of wall time, whichever comes first, checkpointing every ``--chunk``
agent-steps into ``--work`` (resumable: run it again to continue; the opponent pool's
snapshots are kept there too, in ``pool/``, so a resumed training keeps its past selves). Then it writes the
run folder ``--out`` (default ``benchmarks/results/emergence/``), small enough to commit:

- ``run.json``, ``policy.zip``: a run ``marl eval`` reads (``marl eval benchmarks/results/emergence``);
- ``metrics.json``: the curve (one record per training episode: hidden fraction, fort,
  chase share, box movement in preparation, grabs / locks per team, the hiders' return,
  the curriculum's door probability) and the evaluation;
- ``curves.png``: those figures over training, smoothed, with the phase ends marked;
- ``evaluation.md`` / ``evaluation.json``: trained vs trained, random and every scripted
  opponent, ``--eval-episodes`` stochastic episodes each, with standard errors, on the default
  game; ``evaluation_hiders_in_room.*`` the same with the hiders starting in their room, and
  ``evaluation_curriculum_end.*`` at the start the curriculum had reached when training ended;
- ``targets.png`` / ``targets.md`` / ``targets.json``: the issue's three targets over training
  (random hiders vs the trained seekers, trained vs trained forts, trained hiders vs the
  raiders) and the raiders' target again against the raiders that go round boxes,
  ``--target-episodes`` stochastic episodes on the default game at each of
  ``--target-checkpoints`` checkpoints spread over the run;
- ``phase_*.gif``: an episode of the checkpoint at the end of each phase, one GIF per checkpoint
  (phases whose ends pick the same checkpoint share the first one's GIF: ``metrics.json``'s
  ``phase_gifs`` names it and ``shared_with``);
- ``scripted.md`` / ``scripted.json``: the scripted hiders against the scripted seekers
  (the game's own check that it ranks strategies right); ``scripted_hiders_in_room.*``:
  the same with the hiders spawned in their room. ``--scripted-only`` rewrites just these.

``--evaluation-only`` evaluates a written run folder again as the code stands (after a scripted
opponent is added, say): its evaluations, and its targets where ``--work`` still holds its checkpoints.

Phases, read off the smoothed curves: *chasing* ends where the hidden fraction is
lowest; *shelter* ends where the fort rate (or, with no fort, the hidden fraction)
peaks after it; *final* is the last checkpoint.

The training loop (resumable) and the reading of its curve (phases, targets, GIFs, the scripted
table) are :mod:`policies.hide_and_seek.emergence`; this script adds the command line and writes
the run folder.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from dataclasses import asdict, replace
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: benchmarks/<group>/<name>.py)
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from envs.hide_and_seek.config import GRAB_JOINTS, SPAWN_KNOBS  # noqa: E402
from marl.files import read_json, write_json, write_text  # noqa: E402
from marl.runs import RunDir  # noqa: E402
from policies.hide_and_seek.emergence import (CURVE_BIN, CURVE_POINTS, POOL_GROUPS, TARGETS, binned, checkpoints, chunk_agent_steps, gif,  # noqa: E402
                                              learner_episodes, phase_gifs, phases, plot_curves, plot_targets, scripted_markdown,
                                              scripted_table, smoothing_window, split, target_curve, targets_markdown, train)  # fmt: skip
from policies.hide_and_seek.selfplay import SelfPlayConfig  # noqa: E402
from policies.ppo import SharedPPO  # noqa: E402
from policies.training import TrainSpec  # noqa: E402

ENV_KWARGS: dict = {}  # hide_and_seek_v1's defaults: the quadrant, 2 v 2, 2 planks, 80 steps


def env_fn(**extra):
    from envs import hide_and_seek_v1

    return hide_and_seek_v1.parallel_env(**ENV_KWARGS, **extra)


# --- the run folder ----------------------------------------------------------------------------


def write(args, config, env_fn, env_kwargs: dict, env_name: str = "hide_and_seek") -> None:
    work, out = Path(args.work), RunDir(Path(args.out))
    out.root.mkdir(parents=True, exist_ok=True)
    progress = read_json(work / "progress.json", "progress")
    records = progress["curve"]
    chunks = checkpoints(work)
    window = smoothing_window(records)
    curve_bin = max(CURVE_BIN, -(-len(records) // CURVE_POINTS))
    marks = phases(records, window)
    spec = TrainSpec(env=env_name, env_kwargs=dict(env_kwargs), algo="ppo", seed=args.seed, steps=progress["agent_steps"],
                     eval_episodes=args.eval_episodes, gif_steps=env_fn().config.max_cycles)  # fmt: skip
    shutil.copyfile(chunks[-1], out.policy)
    write_json(out.run_json, {"spec": asdict(spec), "selfplay": progress["configs"][-1]["selfplay"] if progress.get("configs") else asdict(config),
                              "selfplay_history": progress.get("configs", []),
                              "created": datetime.now(timezone.utc).isoformat(),
                              "note": "trained by benchmarks/experiments/emergence.py (policies.hide_and_seek.selfplay); marl eval reads it"})  # fmt: skip
    plot_curves(out.root / "curves.png", records, marks, window, env_fn().metadata["name"])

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


# --- the command ---------------------------------------------------------------------------------


def run_arguments(parser, name: str, steps: int, target_checkpoints: int, target_episodes: int, scripted_episodes: int) -> None:
    """The training and run-folder arguments :func:`write` reads, for a design whose folders are named ``name``
    (``runs/<name>``, ``benchmarks/results/<name>``); the second design's script shares them."""
    parser.add_argument("--steps", type=int, default=steps, help="agent-steps budget (the schedules' length)")
    parser.add_argument("--minutes", type=float, default=100.0, help="wall-clock cap on training")
    parser.add_argument("--chunk", type=int, default=1_000_000, help="agent-steps between checkpoints")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--work", default=str(ROOT / "runs" / name), help="training folder (checkpoints, TensorBoard)")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / name), help="the run folder to write")
    parser.add_argument("--eval-episodes", type=int, default=100, help="stochastic episodes per evaluation match-up")
    parser.add_argument("--target-checkpoints", type=int, default=target_checkpoints, help="checkpoints, evenly spread, evaluated in the targets' match-ups")
    parser.add_argument("--target-episodes", type=int, default=target_episodes, help="stochastic episodes per target match-up and checkpoint")
    parser.add_argument("--scripted-episodes", type=int, default=scripted_episodes, help="episodes per cell of the scripted players' table")
    parser.add_argument("--report-only", action="store_true", help="skip training; write the run folder from --work")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    run_arguments(parser, "emergence", steps=70_000_000, target_checkpoints=10, target_episodes=50, scripted_episodes=100)
    parser.add_argument("--team-networks", action=argparse.BooleanOptionalAction, default=SelfPlayConfig.team_networks,
                        help="one set of hidden layers per team, or one shared set (SelfPlayConfig.team_networks, policies.hide_and_seek.team_networks)")
    parser.add_argument("--door-shaping", type=float, default=None,
                        help="door shaping per metre at the start, annealed to 0 over 80%% of the curriculum (the recipe has none)")
    parser.add_argument("--grab-joint", choices=GRAB_JOINTS, default=None,
                        help="the env's grab_joint (default: hide_and_seek_v1's); kept in run.json's env_kwargs")
    parser.add_argument("--default-game-share", type=float, default=SelfPlayConfig.default_game_share,
                        help="share of arenas that always play the default game (SelfPlayConfig.default_game_share)")
    parser.add_argument("--gate-threshold", type=float, default=SelfPlayConfig.curriculum_gate[1],
                        help="the fort rate the curriculum's clock needs to run (SelfPlayConfig.curriculum_gate)")
    parser.add_argument("--advantage-groups", action="store_true",
                        help="standardise the curriculum's and the default game's advantages apart (SelfPlayConfig.advantage_groups)")
    parser.add_argument("--pool-share", type=float, default=SelfPlayConfig.pool_share,
                        help="share of arenas whose hiders come from the opponent pool: random play or past selves (SelfPlayConfig.pool_share)")
    parser.add_argument("--pool-random-share", type=float, default=SelfPlayConfig.pool_random_share,
                        help="the pool's share of random play (SelfPlayConfig.pool_random_share)")
    parser.add_argument("--scripted-only", action="store_true", help="only (re)write the scripted players' tables into --out")
    parser.add_argument("--evaluation-only", action="store_true",
                        help="evaluate the run folder --out again as the code stands (and its targets over training where --work holds its checkpoints); curves and GIFs stay")
    args = parser.parse_args(argv)
    if args.scripted_only:
        write_scripted(Path(args.out), env_fn, args.scripted_episodes)
        return 0
    if args.evaluation_only:
        reevaluate(args, env_fn)
        return 0
    key, _, episodes = SelfPlayConfig.curriculum_gate
    config = SelfPlayConfig(team_networks=args.team_networks, default_game_share=args.default_game_share, advantage_groups=args.advantage_groups,
                            pool_share=args.pool_share, pool_random_share=args.pool_random_share,
                            curriculum_gate=(key, args.gate_threshold, episodes))
    if args.door_shaping is not None:  # annealed like the fort bonus
        curriculum = tuple(c for c in config.curriculum if c[0] != "door_shaping")
        config = replace(config, curriculum=(*curriculum, ("door_shaping", args.door_shaping, 0.0, 0.8)))
    if args.grab_joint is not None:
        ENV_KWARGS["grab_joint"] = args.grab_joint
    if not args.report_only:
        train(args.work, config, env_fn, steps=args.steps, chunk=args.chunk, seed=args.seed, minutes=args.minutes)

    write(args, config, env_fn, ENV_KWARGS)
    return 0


if __name__ == "__main__":
    sys.exit(main())
