"""``marl eval runs/NAME [--episodes K]``: evaluate a trained run and print the table."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from marl.app.training import evaluate_run
from marl.runs import RunDir
from policies.registry import load_policy
from policies.training import TrainSpec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", help="a run folder written by marl train")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per evaluated policy (default 10)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON instead of a table")


def run(args: argparse.Namespace) -> int:
    folder = RunDir(Path(args.run))
    spec = TrainSpec.from_run(folder)
    policy_path = folder.policy if folder.policy.is_file() else folder.checkpoint_policy
    if not policy_path.is_file():
        raise ValueError(f"run: {args.run!r} holds no policy yet (neither policy.zip nor a checkpoint)")
    policy = load_policy(spec.algo, policy_path)
    evaluation = evaluate_run(spec, policy, args.episodes, progress=not args.json, traffic_png=folder.traffic_png)
    if args.json:
        print(json.dumps({k: v for k, v in evaluation.items() if k != "table"}, indent=2))
    else:
        print(f"{spec.algo} on {spec.env} {spec.env_kwargs}, {args.episodes} episodes per policy:\n")
        print(evaluation["table"])
        if "traffic_png" in evaluation:
            print(f"\ntraffic map (occupancy and collisions per cell, per policy): {evaluation['traffic_png']}")
    return 0
