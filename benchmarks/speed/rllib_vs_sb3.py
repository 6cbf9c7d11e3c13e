"""RLlib vs SB3: shared-policy PPO on warehouse_v0 garment, same network, hyper-parameters and budget.

    python benchmarks/speed/rllib_vs_sb3.py --steps 200000 --out benchmarks/results/rllib_vs_sb3.json

Needs the extras ``train`` and ``distributed`` (one venv holds both backends). Each case runs
in a fresh subprocess, so start-up and memory are its own:

- ``sb3``: SB3 + SuperSuit, 2 env copies (``PPOConfig`` defaults), all in one process;
- ``rllib``: RLlib on a local Ray (2 CPUs), 1 env runner stepping 2 env copies;
- ``rllib-driver``: RLlib with the 2 env copies stepped in the driver (``--env-runners 0``).

Same for all: garment layout, 4 robots, 500-step episodes, slip 0.1, shaping 0.02 while
training, PPO with a (64, 64) tanh MLP for policy and value, rollouts of 512 x 2 env steps
(4,096 agent-steps), minibatch 512, 5 epochs, lr 3e-4, clip 0.2, entropy 0.01, seed 0.

Figures per case:

- ``first_iteration_s``: from launching the process (imports, Ray start, building the
  algorithm included) to the end of the first rollout + update;
- ``agent_steps_per_s``: training throughput after the first iteration (rollouts + updates);
- ``deliveries_per_episode``: the trained policy, deterministic, on ``--eval-episodes``
  evaluation episodes (seeds never used in training); ``curve_deliveries``: the mean of the last
  10 training episodes (stochastic actions, with shaping; null, "n/a" in the table, when none ended);
- ``peak_memory_mib``: the peak, over the run, of the summed PSS (proportional set size: shared
  pages split between their users) of the process and every process it started (Ray's GCS,
  raylet, workers...), sampled every 0.25 s.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

CASES = {
    "sb3": {"algo": "ppo", "algo_config": {}},
    "rllib": {"algo": "rllib-ppo", "algo_config": {"env_runners": 1, "envs_per_runner": 2}},
    "rllib-driver": {"algo": "rllib-ppo", "algo_config": {"env_runners": 0, "envs_per_runner": 2}},
}
ENV_KWARGS = {"layout": "garment", "n_robots": 4, "max_cycles": 500, "slip": 0.1}


# --- one case, in its own process ----------------------------------------------------------------


def run_case(name: str, steps: int, eval_episodes: int, launched: float, out: Path) -> None:
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import numpy as np
    from tqdm import tqdm

    from envs.warehouse import report
    from marl.evaluate import run_episodes
    from marl.runs import RunDir
    from policies import registry
    from policies.ppo import PPOConfig
    from policies.training import Curve, TrainSpec

    case = CASES[name]
    spec = TrainSpec(
        env="warehouse", env_kwargs=ENV_KWARGS, algo=case["algo"], seed=0, steps=steps,
        train_overrides={"shaping": 0.02}, algo_config=case["algo_config"],
    )
    config = PPOConfig()
    rollout = config.n_steps * config.n_envs * ENV_KWARGS["n_robots"]
    with tempfile.TemporaryDirectory(prefix="bench-") as folder:
        run = RunDir(Path(folder))
        learner = registry.learner(spec, run, None)
        curve = Curve(spec.env)
        bar = tqdm(disable=True)
        learner.train_chunk(rollout, curve, bar)
        first_iteration_s = time.time() - launched
        start_steps, t0 = learner.agent_steps, time.perf_counter()
        while learner.agent_steps < steps:
            learner.train_chunk(min(rollout * 5, steps - learner.agent_steps), curve, bar)
        train_s = time.perf_counter() - t0
        policy = learner.policy
        learner.close()
    episodes = run_episodes(policy, spec.env_fn(), eval_episodes, 10_000)
    summary = report.summarise(episodes)
    result = {
        "case": name,
        "agent_steps": learner.agent_steps,
        "first_iteration_s": first_iteration_s,
        "agent_steps_per_s": (learner.agent_steps - start_steps) / train_s,
        "train_s": train_s,
        "deliveries_per_episode": summary["deliveries_per_episode"],
        "curve_deliveries": float(np.mean([r["deliveries"] for r in curve.records[-10:]])) if curve.records else None,
        "episodes_in_curve": len(curve.records),
    }
    out.write_text(json.dumps(result))


# --- memory of a process tree ---------------------------------------------------------------------


def _children() -> dict[int, list[int]]:
    tree: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            tree.setdefault(ppid, []).append(int(entry))
    return tree


def tree_pss_kib(root: int) -> int:
    """Summed PSS of ``root`` and all its descendants, in KiB (Linux /proc)."""
    tree, total, todo = _children(), 0, [root]
    while todo:
        pid = todo.pop()
        todo.extend(tree.get(pid, []))
        try:
            for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    total += int(line.split()[1])
                    break
        except OSError:
            pass
    return total


def measure(name: str, steps: int, eval_episodes: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench-out-") as folder:
        out = Path(folder) / "result.json"
        launched = time.time()
        process = subprocess.Popen(
            [sys.executable, __file__, "--case", name, "--steps", str(steps), "--eval-episodes", str(eval_episodes),
             "--launched", repr(launched), "--result", str(out)],
        )
        peak = 0

        def sample():
            nonlocal peak
            while process.poll() is None:
                peak = max(peak, tree_pss_kib(process.pid))
                time.sleep(0.25)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        process.wait()
        sampler.join()
        if process.returncode != 0:
            raise SystemExit(f"case {name} failed with exit status {process.returncode}")
        result = json.loads(out.read_text())
    result["peak_memory_mib"] = peak / 1024
    return result


def table(results: list[dict]) -> str:
    lines = [
        "| case | agent-steps/s | first iteration (s) | deliveries / episode (eval) | deliveries (last 10 training episodes) | peak memory (MiB PSS) |",
        "|------|--------------:|--------------------:|----------------------------:|---------------------------------------:|----------------------:|",
    ]
    for r in results:
        lines.append(
            f"| {r['case']} | {r['agent_steps_per_s']:,.0f} | {r['first_iteration_s']:.1f} | {r['deliveries_per_episode']:.2f} "
            f"| {'n/a' if r['curve_deliveries'] is None else format(r['curve_deliveries'], '.2f')} | {r['peak_memory_mib']:,.0f} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=200_000, help="agent-steps per case (default 200,000)")
    parser.add_argument("--eval-episodes", type=int, default=5, help="evaluation episodes of each trained policy")
    parser.add_argument("--cases", nargs="+", choices=sorted(CASES), default=list(CASES))
    parser.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    parser.add_argument("--case", help=argparse.SUPPRESS)
    parser.add_argument("--launched", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--result", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:  # the subprocess of one case
        run_case(args.case, args.steps, args.eval_episodes, args.launched, args.result)
        return
    results = []
    for name in args.cases:
        print(f"running {name} ({args.steps:,} agent-steps) ...", flush=True)
        results.append(measure(name, args.steps, args.eval_episodes))
        print(json.dumps(results[-1]), flush=True)
    print()
    print(table(results))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        meta = {"steps": args.steps, "eval_episodes": args.eval_episodes, "env_kwargs": ENV_KWARGS, "cpus": os.cpu_count(),
                "python": sys.version.split()[0], "date": time.strftime("%Y-%m-%d")}
        args.out.write_text(json.dumps({"meta": meta, "results": results}, indent=2) + "\n")
        print(f"\nwrote {args.out}")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository
    main()
