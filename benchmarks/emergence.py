"""Emergence benchmark: PPO self-play on hide_and_seek_v1's quadrant, with the phases marked.

One command (``python benchmarks/emergence.py``) trains the recipe of :mod:`policies.hide_and_seek.selfplay`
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
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict, replace
from datetime import datetime
from pathlib import Path

import numpy as np
from tqdm import tqdm

ROOT = Path(__file__).resolve().parents[1]
for folder in (ROOT, ROOT / "benchmarks"):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))

from envs.hide_and_seek.config import GRAB_JOINTS  # noqa: E402
from marl.files import read_json, write_json  # noqa: E402
from policies.hide_and_seek.selfplay import SelfPlayConfig, base_envs, hider_pool, schedules, selfplay_model  # noqa: E402

ENV_KWARGS: dict = {}  # hide_and_seek_v1's defaults: the quadrant, 2 v 2, 2 planks, 80 steps


def env_fn(**extra):
    from envs import hide_and_seek_v1

    return hide_and_seek_v1.parallel_env(**ENV_KWARGS, **extra)


def train(args, config: SelfPlayConfig):
    """Train (or continue) in ``args.work`` until the budget or the time cap; a checkpoint per chunk
    (``chunks/policy_<agent-steps>.zip``, then ``progress.json``: the curve, the curriculum's clock
    and, with an opponent pool, its snapshots' files in ``pool/`` and the next snapshot's agent-step,
    all read back on a resume). Returns the trained SB3 model."""
    import torch
    from stable_baselines3 import PPO

    import emergence_report  # beside this file

    torch.set_num_threads(1)
    work = Path(args.work)
    chunks = work / "chunks"
    chunks.mkdir(parents=True, exist_ok=True)
    progress = work / "progress.json"
    saved = read_json(progress, "progress") if progress.exists() else {"curve": [], "train_seconds": 0.0}
    records: list = saved["curve"]
    # Every recipe this training folder has run with, from the agent-step it took over (a resume
    # may change the recipe, e.g. --default-game-share; the report keeps them in run.json).
    configs: list = saved.get("configs", [])
    if not configs or configs[-1]["selfplay"] != asdict(config):
        configs.append({"from_agent_steps": saved.get("agent_steps", 0), "selfplay": asdict(config)})
    model, vec = selfplay_model(env_fn, config, seed=args.seed, tensorboard_log=str(work / "tb"))
    latest = emergence_report.checkpoints(work)
    if latest:
        model = PPO.load(latest[-1], env=vec, device="cpu")
        model.tensorboard_log = str(work / "tb")
    pool, pool_folder, saved_pool = hider_pool(vec), work / "pool", saved.get("pool", {})
    if latest and pool is not None:
        pool.load(pool_folder, saved_pool.get("snapshots", []), model)
    records = [r for r in records if r["agent_steps"] <= model.num_timesteps]
    envs = base_envs(vec)
    t0 = time.perf_counter()
    bar = tqdm(total=args.steps, initial=model.num_timesteps, unit="agent-step", desc="self-play", mininterval=30)
    callback = schedules(config, args.steps, records, bar, envs, clock=saved.get("curriculum_clock", 0),
                         next_snapshot=saved_pool.get("next_snapshot") if latest else None)  # fmt: skip
    while model.num_timesteps < args.steps and time.perf_counter() - t0 < 60 * args.minutes:
        model.learn(min(args.chunk, args.steps - model.num_timesteps), callback=callback, reset_num_timesteps=False, tb_log_name="ppo")
        model.save(chunks / f"policy_{model.num_timesteps}.zip")
        elapsed = time.perf_counter() - t0
        pooled = {"pool": {"snapshots": pool.save(pool_folder), "next_snapshot": callback.next_snapshot}} if pool is not None else {}
        write_json(progress, {"agent_steps": model.num_timesteps, "curriculum_clock": callback.clock, "configs": configs,
                              "curve": records, "train_seconds": saved["train_seconds"] + elapsed, **pooled})  # fmt: skip
        print(f"[{datetime.now():%H:%M:%S}] {model.num_timesteps:,} agent-steps, {elapsed / 60:.1f} min", flush=True)
    bar.close()
    return model


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=70_000_000, help="agent-steps budget (the schedules' length)")
    parser.add_argument("--minutes", type=float, default=100.0, help="wall-clock cap on training")
    parser.add_argument("--chunk", type=int, default=1_000_000, help="agent-steps between checkpoints")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--work", default=str(ROOT / "runs" / "emergence"), help="training folder (checkpoints, TensorBoard)")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "emergence"), help="the run folder to write")
    parser.add_argument("--eval-episodes", type=int, default=100, help="stochastic episodes per evaluation match-up")
    parser.add_argument("--target-checkpoints", type=int, default=10, help="checkpoints, evenly spread, evaluated in the targets' match-ups")
    parser.add_argument("--target-episodes", type=int, default=50, help="stochastic episodes per target match-up and checkpoint")
    parser.add_argument("--scripted-episodes", type=int, default=100, help="episodes per cell of the scripted players' table")
    parser.add_argument("--report-only", action="store_true", help="skip training; write the run folder from --work")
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
    import emergence_report  # beside this file

    if args.scripted_only:
        emergence_report.write_scripted(Path(args.out), env_fn, args.scripted_episodes)
        return 0
    if args.evaluation_only:
        emergence_report.reevaluate(args, env_fn)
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
        train(args, config)

    emergence_report.write(args, config, env_fn, ENV_KWARGS)
    return 0


if __name__ == "__main__":
    sys.exit(main())
