"""``marl train --workers W``: the wall-clock gain of stepping the arenas in W processes.

Trains the README's main job (PPO, ``garment``, 4 robots, 500 steps, slip 0.1, shaping
0.02; 16 arenas) for ``--steps`` agent-steps with each worker count in ``--workers``,
``--repeats`` times in alternation (1, 2, 1, 2, ...) so that other load on a shared
machine falls on both alike, and reports per run: the training loop's wall seconds
(``metrics.json``'s ``train_seconds``, worker start-up included), the learner process's
CPU seconds, and the load average before it. The figure of merit is wall-clock: workers
spend more CPU in all (each step crosses a pipe), and only pay where a core is idle.

    python benchmarks/speed/workers.py [--steps 200000] [--workers 1 2] [--repeats 2]

Prints a table and writes ``benchmarks/results/workers.json``.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: benchmarks/<group>/<name>.py)
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from marl.files import write_json  # noqa: E402

MAIN_JOB = {"layout": "garment", "n_robots": 4, "max_cycles": 500, "slip": 0.1}


def run(workers: int, steps: int) -> dict:
    from marl.app.training import train
    from policies.training import TrainSpec

    spec = TrainSpec(env="warehouse", env_kwargs=dict(MAIN_JOB), algo="ppo", steps=steps, train_overrides={"shaping": 0.02},
                     eval_episodes=1, gif_steps=0, checkpoint_every=steps)  # fmt: skip
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench-workers-") as folder:
        metrics = train(spec, Path(folder) / "run", progress=False, learner_options={"workers": workers} if workers > 1 else None)
    return {
        "workers": workers,
        "agent_steps": metrics["agent_steps"],
        "train_wall_s": metrics["train_seconds"],
        "learner_cpu_s": metrics["train_cpu_seconds"],
        "load_before": round(load_before, 2),
        "load_after": round(os.getloadavg()[0], 2),
        "deliveries": metrics["evaluation"]["rows"]["trained (ppo)"]["deliveries_per_episode"],
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "workers.json"))
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    runs = []
    for repeat in range(args.repeats):
        for workers in args.workers:
            runs.append(run(workers, args.steps))
            r = runs[-1]
            print(f"workers {workers} (round {repeat + 1}): {r['train_wall_s']:.1f} s wall, learner {r['learner_cpu_s']:.1f} CPU-s, "
                  f"load {r['load_before']} -> {r['load_after']}", flush=True)  # fmt: skip
    print(f"\nmain job, {args.steps:,} agent-steps ({os.cpu_count()} cores)\n")
    print("| workers | training wall (s), each round | best | learner CPU-s | load average before | wall gain vs 1 |")
    print("| ---: | --- | ---: | ---: | --- | ---: |")
    best_one = min(r["train_wall_s"] for r in runs if r["workers"] == args.workers[0])
    for workers in args.workers:
        mine = [r for r in runs if r["workers"] == workers]
        best = min(r["train_wall_s"] for r in mine)
        walls = ", ".join(f"{r['train_wall_s']:.1f}" for r in mine)
        loads = ", ".join(f"{r['load_before']}" for r in mine)
        print(f"| {workers} | {walls} | {best:.1f} | {min(r['learner_cpu_s'] for r in mine):.1f} | {loads} | {best_one / best:.2f}x |")
    write_json(args.out, {"steps": args.steps, "cores": os.cpu_count(), "date": time.strftime("%Y-%m-%d %H:%M"), "runs": runs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
