"""Fleet benchmark: the classical fleet planner against random play, the congestion-blind planner and learners.

For ``garment`` with 4 and 8 robots and ``large`` with 32, every policy plays

- the continuing task (500 steps an episode): deliveries per episode, collisions
  per 1,000 steps;
- the batch task, 40 parts: the makespan (mean and standard error over the
  batches finished within ``--batch-cycles`` steps) and the share finished;

and the time each policy's ``act`` takes per env step (all robots), measured on the
continuing episodes. Policies: random, the congestion-blind exact planner (each
robot follows the single-robot optimum), the classical fleet planner (prioritized
cooperative A*), and trained IQL / PPO fleets when ``--runs`` holds run folders
named ``LAYOUT-ROBOTS-ALGO`` (``marl train warehouse --algo iql|ppo --layout garment
--robots 4 --out RUNS/garment-4-iql``). References: robots x the single-robot
optimum (deliveries) and 40 / robots x its expected cycle (makespan).

Writes ``benchmarks/results/fleet.json`` and one traffic map per case
(``benchmarks/results/fleet/traffic_LAYOUT_ROBOTS.png``), and prints the table::

    python benchmarks/experiments/fleet.py [--episodes 10] [--batch-episodes 5] [--runs DIR]
"""

from __future__ import annotations

import argparse
import platform
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from marl.progress import tqdm

from envs import warehouse_v0
from envs.warehouse import mdp, report
from marl.evaluate import run_episodes
from marl.files import write_json
from marl.heatmap import TrafficRecorder, save_traffic_map
from policies.warehouse.fleet_planner import FleetPlanner
from policies.warehouse.planner import ValueIterationPolicy
from policies.random_policy import RandomPolicy

CASES = (("garment", 4), ("garment", 8), ("large", 32))
PARTS = 40
SEED = 10_000


class Timed:
    """Wraps a policy and adds up the wall time of its ``act`` calls (one call = one env step)."""

    def __init__(self, policy):
        self.policy, self.seconds, self.calls = policy, 0.0, 0

    def act(self, observations, deterministic: bool = True):
        started = time.perf_counter()
        actions = self.policy.act(observations, deterministic=deterministic)
        self.seconds += time.perf_counter() - started
        self.calls += 1
        return actions


def policies_for(layout: str, robots: int, runs: Path | None) -> dict:
    """name -> function env -> policy (so the planners read the env they act in)."""
    out = {
        "random": lambda env: RandomPolicy(env, seed=0),
        "value iteration (each robot alone)": ValueIterationPolicy,
        "fleet planner (cooperative A*)": FleetPlanner,
    }
    if runs is not None:
        from policies.registry import load_policy

        for algo in ("iql", "ppo"):
            folder = runs / f"{layout}-{robots}-{algo}"
            if (folder / "policy.zip").is_file():
                trained = load_policy(algo, folder / "policy.zip")
                out[f"{algo} (trained)"] = lambda env, trained=trained: trained
    return out


def run_case(layout: str, robots: int, args, out_dir: Path) -> dict:
    continuing = dict(layout=layout, n_robots=robots, max_cycles=500)
    batch = dict(layout=layout, n_robots=robots, max_cycles=args.batch_cycles, task="batch", n_parts=PARTS)
    rows, traffic = {}, {}
    for name, make in policies_for(layout, robots, args.runs).items():
        timers = []

        def timed(env, make=make):
            timers.append(Timed(make(env)))
            return timers[-1]

        traffic[name] = TrafficRecorder(warehouse_v0.parallel_env(**continuing).plan)
        desc = f"{layout}-{robots} {name.split(' (')[0]}"
        rate = report.summarise(run_episodes(timed, lambda: warehouse_v0.parallel_env(**continuing), args.episodes, SEED,
                                                      desc=desc, recorder=traffic[name]))  # fmt: skip
        timer = timers[-1]
        span = report.summarise(run_episodes(make, lambda: warehouse_v0.parallel_env(**batch), args.batch_episodes, SEED,
                                                      desc=f"{desc} batch"))  # fmt: skip
        ms_per_step = 1000.0 * timer.seconds / max(timer.calls, 1)
        rows[name] = {
            "deliveries_per_episode": rate["deliveries_per_episode"],
            "deliveries_se": rate["deliveries_per_episode_std"] / np.sqrt(rate["episodes"]),
            "collisions_per_1000_steps": rate["collisions_per_1000_steps"],
            "mean_delivery_time": rate["mean_delivery_time"],
            "makespan": span["makespan"],
            "makespan_se": span["makespan_se"],
            "batches_finished": span["batches_finished"],
            "act_ms_per_step": ms_per_step,
            "act_ms_per_robot_step": ms_per_step / robots,
        }
        if isinstance(timer.policy, FleetPlanner):
            rows[name]["search_failures_per_1000_robot_steps"] = 1000.0 * timer.policy.failures / (timer.calls * robots)
    picture = save_traffic_map(out_dir / f"traffic_{layout}_{robots}.png", traffic, scale=40 if layout == "garment" else 24)
    return {
        "layout": layout,
        "robots": robots,
        "rows": rows,
        "upper_reference_deliveries": mdp.upper_reference(continuing)["deliveries_per_episode"],
        "batch_reference_makespan": mdp.batch_reference(batch)["makespan"],
        "traffic_png": str(picture),
    }


def targets(case: dict) -> dict:
    """The issue's targets: beat the congestion-blind planner on deliveries with at most a fifth of its
    collisions, and plan in under 1 ms per robot per step on large."""
    fleet, blind = case["rows"]["fleet planner (cooperative A*)"], case["rows"]["value iteration (each robot alone)"]
    out = {
        "more_deliveries_than_blind": fleet["deliveries_per_episode"] > blind["deliveries_per_episode"],
        "collisions_share_of_blind": fleet["collisions_per_1000_steps"] / max(blind["collisions_per_1000_steps"], 1e-9),
    }
    out["at_most_a_fifth_of_blind_collisions"] = out["collisions_share_of_blind"] <= 0.2
    if case["layout"] == "large":
        out["under_1_ms_per_robot_step"] = fleet["act_ms_per_robot_step"] < 1.0
    return out


def table(cases: list[dict]) -> str:
    header = ["case", "policy", "deliveries / episode", "collisions / 1,000 steps", f"makespan, {PARTS} parts (steps)",
              "act time / step (ms)", "per robot (ms)"]  # fmt: skip
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for case in cases:
        label = f"{case['layout']}, {case['robots']} robots"
        for name, r in case["rows"].items():
            if r["makespan"] is None:
                span = f"not finished in {case.get('batch_cycles', '?')} steps"
            else:
                se = f" ± {r['makespan_se']:.1f}" if r["makespan_se"] is not None else ""
                finished = "" if r["batches_finished"] == 1 else f" ({100 * r['batches_finished']:.0f}% finished)"
                span = f"{r['makespan']:.1f}{se}{finished}"
            lines.append(f"| {label} | {name} | {r['deliveries_per_episode']:.1f} ± {r['deliveries_se']:.1f} | "
                         f"{r['collisions_per_1000_steps']:.0f} | {span} | {r['act_ms_per_step']:.3f} | {r['act_ms_per_robot_step']:.4f} |")  # fmt: skip
        lines.append(f"| {label} | reference (robots x single-robot optimum) | {case['upper_reference_deliveries']:.1f} | - | "
                     f"{case['batch_reference_makespan']:.1f} | - | - |")  # fmt: skip
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10, help="continuing episodes (500 steps) per policy and case")
    parser.add_argument("--batch-episodes", type=int, default=5, help=f"batch episodes ({PARTS} parts) per policy and case")
    parser.add_argument("--batch-cycles", type=int, default=2000, help="max_cycles of a batch episode (an unfinished batch has no makespan)")
    parser.add_argument("--runs", type=Path, default=None, help="folder of trained runs named LAYOUT-ROBOTS-ALGO (optional)")
    parser.add_argument("--cases", default="all", help="comma-separated LAYOUT-ROBOTS cases (default: all three)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = parser.parse_args(argv)
    for name in ("episodes", "batch_episodes", "batch_cycles"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')}: must be an integer >= 1, got {getattr(args, name)}")
    chosen = CASES if args.cases == "all" else tuple((c.split("-")[0], int(c.split("-")[1])) for c in args.cases.split(","))
    cases = []
    for layout, robots in tqdm(chosen, desc="cases", unit="case"):
        case = run_case(layout, robots, args, args.out / "fleet")
        case["batch_cycles"] = args.batch_cycles
        case["targets"] = targets(case)
        cases.append(case)
    result = {
        "benchmark": "fleet",
        "created": datetime.now(timezone.utc).isoformat(),
        "python": platform.python_version(),
        "machine": platform.platform(),
        "episodes": args.episodes,
        "batch_episodes": args.batch_episodes,
        "batch_parts": PARTS,
        "cases": cases,
    }
    write_json(args.out / "fleet.json", result)
    print(table(cases))
    for case in cases:
        print(f"{case['layout']}-{case['robots']} targets: {case['targets']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
