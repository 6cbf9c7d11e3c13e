"""``marl eval runs/NAME [--episodes K] [--seed S] [--json]``: evaluate a trained run and print the table.

The number of episodes defaults to the env report's ``EVAL_EPISODES`` (hide-and-seek: 100
stochastic episodes per match-up) or 5, as the README's table; ``--json`` prints the env report's JSON form
(``as_json``) when it has one, else the evaluation's figures.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from marl.app.training import evaluate_run, load_run
from marl.runs import RunDir
from marl.validation import check_integer_at_least

#: Episodes per evaluated policy, as in ``marl train --eval-episodes`` and the README's table.
DEFAULT_EPISODES = 5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", help="a run folder written by marl train")
    parser.add_argument("--episodes", type=int, default=None, help=f"episodes per evaluated policy (default: the env's report's own count where it sets one, else {DEFAULT_EPISODES})")
    parser.add_argument("--seed", type=int, default=None, help="seed of the first episode (default 10000 + the run's seed)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON instead of a table")


def run(args: argparse.Namespace) -> int:
    if args.episodes is not None:  # the options first, before any file is read
        check_integer_at_least("--episodes", args.episodes, 1)
    if args.seed is not None:
        check_integer_at_least("--seed", args.seed, 0)
    spec, policy = load_run(args.run)
    report = spec.entry.load_report()
    episodes = args.episodes if args.episodes is not None else getattr(report, "EVAL_EPISODES", DEFAULT_EPISODES)
    evaluation = evaluate_run(spec, policy, episodes, progress=not args.json, seed=args.seed,
                              traffic_png=RunDir(Path(args.run)).traffic_png)  # fmt: skip
    if args.json:
        as_json = getattr(report, "as_json", None)
        figures = as_json(evaluation["rows"]) if as_json else {k: v for k, v in evaluation.items() if k != "table"}
        print(json.dumps(figures, indent=2))
    else:
        print(f"{spec.algo} on {spec.env} {spec.env_kwargs}, {episodes} episodes per policy:\n")
        print(evaluation["table"])
        if "traffic_png" in evaluation:
            print(f"\ntraffic map (occupancy and collisions per cell, per policy): {evaluation['traffic_png']}")
    return 0
