"""``marl eval runs/NAME [--episodes K]``: evaluate a trained run and print the table."""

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
    parser.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help=f"episodes per evaluated policy (default {DEFAULT_EPISODES})")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON instead of a table")


def run(args: argparse.Namespace) -> int:
    check_integer_at_least("--episodes", args.episodes, 1)
    spec, policy = load_run(args.run)
    evaluation = evaluate_run(spec, policy, args.episodes, progress=not args.json, traffic_png=RunDir(Path(args.run)).traffic_png)
    if args.json:
        print(json.dumps({k: v for k, v in evaluation.items() if k != "table"}, indent=2))
    else:
        print(f"{spec.algo} on {spec.env} {spec.env_kwargs}, {args.episodes} episodes per policy:\n")
        print(evaluation["table"])
        if "traffic_png" in evaluation:
            print(f"\ntraffic map (occupancy and collisions per cell, per policy): {evaluation['traffic_png']}")
    return 0
