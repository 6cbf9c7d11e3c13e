"""``marl train ENV --algo ppo|iql --steps N --out runs/NAME``: train, checkpoint, evaluate, draw.

``--steps`` counts agent-steps (one step of one agent) on every algorithm.
See :mod:`marl.training` for what the run folder holds afterwards.
"""

from __future__ import annotations

import argparse

from envs import registry
from marl.training import ALGOS, TrainSpec, train


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("env", choices=sorted(registry.ENVS), help="which env to train on")
    parser.add_argument("--algo", choices=ALGOS, default="ppo", help="shared-policy PPO (default) or independent Q-learners")
    parser.add_argument("--steps", type=int, default=300_000, help="agent-steps to train (default 300,000)")
    parser.add_argument("--out", default=None, help="run folder (default runs/ENV-ALGO)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the env, the learner and the evaluation")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    parser.add_argument("--checkpoint-every", type=int, default=0, help="agent-steps between checkpoints (default steps/10)")
    parser.add_argument("--eval-episodes", type=int, default=5, help="evaluation episodes per policy (default 5)")
    parser.add_argument("--gif-steps", type=int, default=200, help="env steps in the GIF of the trained agents")
    parser.add_argument("--shaping", type=float, default=0.02, help="warehouse: potential-based shaping while training (0 = off; default 0.02)")
    parser.add_argument("--exploration", choices=("epsilon", "optimistic", "ucb"), default="epsilon", help="iql: exploration strategy")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars (for logs)")
    for entry in registry.ENVS.values():
        entry.add_options(parser)


def spec_from_args(args: argparse.Namespace) -> TrainSpec:
    entry = registry.get(args.env)
    overrides = {"shaping": args.shaping} if args.env == "warehouse" and args.shaping else {}
    algo_config = {"exploration": args.exploration} if args.algo == "iql" else {}
    return TrainSpec(
        env=args.env,
        env_kwargs=entry.kwargs(args),
        algo=args.algo,
        seed=args.seed,
        steps=args.steps,
        train_overrides=overrides,
        algo_config=algo_config,
        checkpoint_every=args.checkpoint_every,
        eval_episodes=args.eval_episodes,
        gif_steps=args.gif_steps,
    )


def run(args: argparse.Namespace) -> int:
    out = args.out or f"runs/{args.env}-{args.algo}"
    metrics = train(spec_from_args(args), out, resume=args.resume, progress=not args.no_progress)
    evaluation = metrics["evaluation"]
    print(f"\ntrained {metrics['agent_steps']:,} agent-steps in {metrics['train_seconds']:.0f} s; run folder: {out}/")
    print(evaluation["table"])
    return 0
