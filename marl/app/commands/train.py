"""``marl train ENV --algo ppo|iql --steps N --out runs/NAME``: train, checkpoint, evaluate, draw.

``--steps`` counts agent-steps (one step of one agent) on every algorithm and backend.
``--backend rllib`` trains the shared PPO policy on Ray RLlib instead of SB3, on a local Ray
or, with ``--address HOST:PORT``, on a running cluster (see docs/distributed.md); it needs
the optional extra ``marl-arena[distributed]``.
See :mod:`marl.app.training` for what the run folder holds afterwards.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from envs import registry
from marl.app import options
from marl.app.training import summary_line, train
from marl.files import check_folder_path
from marl.runs import RunDir
from policies import registry as policies
from marl.validation import check_integer_at_least
from policies.training import TrainSpec

BACKENDS = ("sb3", "rllib")
DEFAULT_STEPS = 300_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("env", choices=sorted(registry.ENVS), help="which env to train on")
    parser.add_argument("--algo", choices=("ppo", "iql"), default="ppo", help="shared-policy PPO (default) or independent Q-learners")
    parser.add_argument(
        "--backend", choices=BACKENDS, default="sb3",
        help="sb3: stable-baselines3 / our own learners on this machine (default); rllib: Ray RLlib, one machine to a cluster (ppo only)",
    )
    group = parser.add_argument_group("rllib backend (--backend rllib)")
    group.add_argument("--address", default=None, metavar="HOST:PORT", help="join the running Ray cluster there (default: start a local Ray on 127.0.0.1)")
    group.add_argument("--env-runners", type=int, default=None, help="RLlib env runners, one CPU each (default 1; 0 = sample in the driver)")
    group.add_argument("--envs-per-runner", type=int, default=None, help="env copies each env runner steps together (default 2)")
    parser.add_argument("--steps", type=int, default=None, help=f"agent-steps to train (default {DEFAULT_STEPS:,}; with --resume: the run's own budget)")
    parser.add_argument("--out", default=None, help="run folder (default runs/ENV-ALGO)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the env, the learner and the evaluation")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    parser.add_argument("--checkpoint-every", type=int, default=0, help="agent-steps between checkpoints (default steps/10)")
    parser.add_argument("--eval-episodes", type=int, default=5, help="evaluation episodes per policy (default 5)")
    parser.add_argument("--gif-steps", type=int, default=200, help="env steps in the GIF of the trained agents")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars (for logs)")
    parser.add_argument("--workers", type=int, default=1, help="ppo: processes that step the arenas (default 1; must divide --n-envs)")
    options.add_env_options(parser, registry.ENVS.values(), train=True)
    options.add_algorithm_options(parser, policies.ALGORITHMS)


def _rllib_options(args: argparse.Namespace) -> dict:
    """``env_runners`` / ``envs_per_runner`` for --backend rllib; an error if given to sb3."""
    given = [name for name in ("address", "env_runners", "envs_per_runner") if getattr(args, name, None) is not None]
    if args.backend != "rllib":
        if given:
            raise ValueError(f"--{given[0].replace('_', '-')}: only with --backend rllib")
        return {}
    if args.algo != "ppo":
        raise ValueError(f"--algo: --backend rllib trains ppo only, got {args.algo!r}")
    env_runners = 1 if args.env_runners is None else args.env_runners
    envs_per_runner = 2 if args.envs_per_runner is None else args.envs_per_runner
    check_integer_at_least("--env-runners", env_runners, 0)
    check_integer_at_least("--envs-per-runner", envs_per_runner, 1)
    if args.address is not None and not args.address.strip():
        raise ValueError("--address: must be HOST:PORT of a running Ray head, got an empty string")
    return {"env_runners": env_runners, "envs_per_runner": envs_per_runner}


def spec_from_args(args: argparse.Namespace) -> TrainSpec:
    entry = registry.get(args.env)
    backend = getattr(args, "backend", "sb3")
    if backend == "rllib":
        algo_config = _rllib_options(args)
    else:
        algo_config = options.algo_config(policies.ALGORITHMS, args.algo, args)
    options.refuse_other_envs_options(entry, registry.ENVS.values(), args)
    env_kwargs, train_overrides = options.env_kwargs(entry, args), options.env_kwargs(entry, args, train=True)
    if not args.resume:  # (a resumed run uses its own saved options)
        options.check_env_kwargs(entry, {**env_kwargs, **train_overrides})
    return TrainSpec(
        env=args.env,
        env_kwargs=env_kwargs,
        algo="rllib-ppo" if backend == "rllib" else args.algo,
        seed=args.seed,
        steps=DEFAULT_STEPS if args.steps is None else args.steps,
        train_overrides=train_overrides,
        algo_config=algo_config,
        checkpoint_every=args.checkpoint_every,
        eval_episodes=args.eval_episodes,
        gif_steps=args.gif_steps,
    )


def run(args: argparse.Namespace) -> int:
    _rllib_options(args)
    if args.backend == "rllib" and args.address:
        # The Ray driver runs in a child process, so that losing the cluster's head (which ends
        # the driver at once, without a Python exception) still ends `marl train` with one clear line.
        from policies.rllib_supervisor import run_driver_in_child

        return run_driver_in_child(_train, args, args.address, Path(_out_folder(args)))
    return _train(args)


def _out_folder(args: argparse.Namespace) -> str:
    return args.out or f"runs/{args.env}-{spec_from_args(args).algo}"


def _train(args: argparse.Namespace) -> int:
    spec = spec_from_args(args)
    out = _out_folder(args)
    check_folder_path(out, "--out")
    learner_options = {}
    if args.backend == "rllib":
        from policies import rllib_backend  # imports Ray only when it is installed

        rllib_backend.require_ray()  # the install command, before anything is written
        if args.resume or not RunDir(Path(out)).run_json.exists():  # (else train() explains at once)
            # Join the cluster (or start the local Ray) before run.json is written, so a wrong
            # --address leaves no half-made run folder behind.
            rllib_backend.start_ray(args.address, spec.algo_config["env_runners"])
        learner_options = {"address": args.address}
    if args.workers != 1:
        if spec.algo != "ppo":
            raise ValueError(f"--workers: spreads the arenas of --algo ppo over processes; not for {spec.algo}")
        if args.workers < 1:
            raise ValueError(f"--workers: must be an integer >= 1, got {args.workers}")
        learner_options = {"workers": args.workers}
    metrics = train(
        spec, out, resume=args.resume, progress=not args.no_progress, learner_options=learner_options,
        resume_steps=args.steps,
    )
    if metrics.get("complete"):
        return 0  # a finished run: train() said so, nothing was done
    evaluation = metrics["evaluation"]
    print(f"\n{summary_line(metrics)}; run folder: {out}/")
    print(evaluation["table"])
    return 0
