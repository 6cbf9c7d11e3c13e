"""Distributed training on two real Ray nodes (two network namespaces), and a node lost mid-run.

    sudo PYTHONPATH=. .venv/bin/python benchmarks/tools/two_node_ray.py --steps 81920 \\
        --out benchmarks/results/two_node_ray.json

Needs root, ``ip netns`` and ``unshare``, and the extras ``train`` and ``distributed``. The
cluster is :class:`policies.rllib_netns.TwoNodeCluster`: a Ray head at 10.77.15.1 and a worker node at
10.77.15.2, each in its own network and PID namespace, joined by a veth pair, token
authentication, the ports of docs/distributed.md. Every case builds a fresh cluster and
runs ``marl train warehouse --backend rllib --address 10.77.15.1:6379 --env-runners 2``
from the head's namespace, as a user would; the cluster is torn down (and the teardown
verified) after each case and on any failure.

Cases, the same budget and options for all (garment, 4 robots, 500-step episodes, 2 env
runners x 2 envs, seed 0):

- ``one_node``: the head alone (2 CPUs): both env runners on it;
- ``two_nodes``: head (2 CPUs) + worker (2 CPUs): Ray places one runner on each;
  these two run ``--repeats`` times each, in turns, and the table keeps each one's fastest
  run (the machine is shared: a burst of other load should not decide the comparison);
- ``worker_lost``: as ``two_nodes``; once the run has passed ``--kill-at`` of its budget the
  worker node's processes are all ended (SIGKILL to its PID namespace). Measured: when Ray
  marks the node dead, when the lost runner is alive again on the head, the extra time the
  run took, whether it finished its budget; then ``marl eval`` on the run folder;
- ``head_lost``: as ``two_nodes``, a checkpoint every quarter of the budget; just after the
  first checkpoint and one more iteration, the head's processes are all ended. Measured:
  the driver's exit status and its message, the agent-steps lost (trained since the last
  checkpoint), then ``--resume`` of the run on a fresh local Ray (no ``--address``) to the
  whole budget, and ``marl eval``.

The two "nodes" share this machine's cores: the figures prove placement and recovery,
not speed-up (on our 2-core VM the two cases run the same processes on the same cores).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: benchmarks/<group>/<name>.py)
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from policies import rllib_netns  # noqa: E402  (the cluster harness)

CASES = ("one_node", "two_nodes", "worker_lost", "head_lost")
#: Seconds without a progress-bar update after which a training is stopped as unable to progress
#: (an iteration takes 10-30 s on a quiet 2-core machine; a machine loaded 7x did not finish in 20 minutes).
STALL = 300.0
ROBOTS, MAX_CYCLES, ROLLOUT_ENV_STEPS = 4, 500, 1024


def train_args(out: Path, steps: int, robots: int, extra: tuple = ()) -> list[str]:
    return [
        "train", "warehouse", "--backend", "rllib", "--address", rllib_netns.ADDRESS, "--env-runners", "2",
        "--envs-per-runner", "2", "--steps", str(steps), "--out", str(out), "--layout", "garment",
        "--robots", str(robots), "--max-cycles", str(MAX_CYCLES), "--eval-episodes", "2", "--gif-steps", "50", *extra,
    ]


def _placement(cluster: rllib_netns.TwoNodeCluster) -> dict[str, list[str]]:
    """Every env runner of the training job: the node addresses it ran on, in order."""
    history = cluster.runner_history()
    return {actor: [e["node_ip"] for e in entries if e["state"] == "ALIVE"] for actor, entries in history.items()}


def _iteration_seconds(progress: list[tuple[float, int]]) -> list[float]:
    times = [t for t, steps in progress if steps > 0]
    return [round(b - a, 2) for a, b in zip(times, times[1:])]


def _metrics(out: Path) -> dict:
    metrics = json.loads((out / "metrics.json").read_text())
    return {k: metrics[k] for k in ("agent_steps", "train_seconds", "agent_steps_per_second", "resumed_from_agent_steps")}


def run_plain(case: str, steps: int, robots: int) -> dict:
    with rllib_netns.TwoNodeCluster(head_cpus=2, worker_cpus=2, worker=case == "two_nodes") as cluster:
        out = cluster.workdir / "run"
        t0 = time.time()
        train = cluster.marl(*train_args(out, steps, robots))
        code = train.wait(timeout=1800, stall=STALL)
        if code != 0:
            raise RuntimeError(f"{case}: marl train failed ({code}):\n{train.stderr[-3000:]}")
        result = {
            "nodes": sorted(cluster._alive_ips(cluster.snapshots[-1])), "wall_seconds": round(time.time() - t0, 1),
            "load_average_1min_after": round(os.getloadavg()[0], 2),
            **_metrics(out), "placement": _placement(cluster), "iteration_seconds": _iteration_seconds(train.progress),
            "head_sockets": cluster.sockets("head"), "head_interfaces": cluster.interfaces("head"),
        }
        if case == "two_nodes":
            result["worker_sockets"] = cluster.sockets("worker")
            result["worker_interfaces"] = cluster.interfaces("worker")
    result["teardown"] = cluster.closed
    return result


def run_worker_lost(steps: int, robots: int, kill_at: float) -> dict:
    per_iteration = ROLLOUT_ENV_STEPS * robots
    kill_steps = max(per_iteration, int(steps * kill_at) // per_iteration * per_iteration)
    with rllib_netns.TwoNodeCluster(head_cpus=2, worker_cpus=2) as cluster:
        out = cluster.workdir / "run"
        t0 = time.time()
        train = cluster.marl(*train_args(out, steps, robots))
        train.wait_for_steps(kill_steps, timeout=900, stall=STALL)
        killed = cluster.kill("worker")
        code = train.wait(timeout=1800, stall=STALL)
        if code != 0:
            raise RuntimeError(f"worker_lost: marl train failed ({code}):\n{train.stderr[-3000:]}")
        history = cluster.runner_history()
        restarted = [e for entries in history.values() for e in entries if e["restarts"] > 0 and e["state"] == "ALIVE"]
        dead = cluster.node_death_time(rllib_netns.WORKER_IP)
        times = [t for t, s in train.progress if s > 0]
        after = [t for t in times if t > killed]
        before = _iteration_seconds([p for p in train.progress if p[0] <= killed])
        evaluation = cluster.marl("eval", str(out), "--episodes", "2", "--json", role=None)
        eval_code = evaluation.wait(timeout=600)
        result = {
            "wall_seconds": round(time.time() - t0, 1), **_metrics(out), "placement": _placement(cluster),
            "killed_at_agent_steps": max(s for t, s in train.progress if t <= killed),
            "node_marked_dead_after_s": round(dead - killed, 1) if dead else None,
            "runner_alive_on_head_after_s": round(min(e["t"] for e in restarted) - killed, 1) if restarted else None,
            "restarted_runner_node": restarted[0]["node_ip"] if restarted else None,
            "first_iteration_after_kill_s": round(after[0] - killed, 1) if after else None,
            "median_iteration_before_kill_s": statistics.median(before) if before else None,
            "iteration_seconds": _iteration_seconds(train.progress),
            "eval_exit_status": eval_code,
            "eval_trained_deliveries": json.loads(evaluation.stdout)["rows"]["trained (rllib-ppo)"]["deliveries_per_episode"] if eval_code == 0 else None,
        }
    result["teardown"] = cluster.closed
    return result


def run_head_lost(steps: int, robots: int) -> dict:
    per_iteration = ROLLOUT_ENV_STEPS * robots
    every = max(per_iteration, steps // 4)
    with rllib_netns.TwoNodeCluster(head_cpus=2, worker_cpus=2) as cluster:
        out = cluster.workdir / "run"
        train = cluster.marl(*train_args(out, steps, robots, ("--checkpoint-every", str(every))))
        first_checkpoint = -(-every // per_iteration) * per_iteration
        train.wait_for_steps(first_checkpoint + per_iteration, timeout=900, stall=STALL)
        at_kill = train.progress[-1][1]
        killed = cluster.kill("head")
        code = train.wait(timeout=300)
        lines = [line for line in train.stderr.splitlines() if line.startswith("marl train")]
        checkpoint = json.loads((out / "checkpoint" / "progress.json").read_text())["agent_steps"]
        resume = cluster.marl(
            "train", "warehouse", "--backend", "rllib", "--out", str(out), "--resume", "--steps", str(steps), "--no-progress",
            role=None, env={"RAY_TMPDIR": str(cluster.workdir / "l")},
        )
        resume_code = resume.wait(timeout=1800, stall=STALL)
        evaluation = cluster.marl("eval", str(out), "--episodes", "2", "--json", role=None)
        eval_code = evaluation.wait(timeout=600)
        result = {
            "killed_at_agent_steps": at_kill, "driver_exit_status": code,
            "driver_exit_after_s": round(train.ended - killed, 1) if train.ended else None,
            "error_line": lines[-1] if lines else None, "traceback_printed": "Traceback" in train.stderr,
            "checkpoint_agent_steps": checkpoint, "agent_steps_lost": at_kill - checkpoint,
            "resume_exit_status": resume_code, "resume": _metrics(out) if resume_code == 0 else resume.stderr[-2000:],
            "eval_exit_status": eval_code,
        }
    result["teardown"] = cluster.closed
    return result


def _versions() -> dict:
    import ray
    import torch

    return {"python": platform.python_version(), "ray": ray.__version__, "torch": torch.__version__, "machine": platform.processor() or platform.machine()}


def table(results: dict) -> str:
    rows = ["| case | agent-steps | training (s) | agent-steps/s (fastest) | every run | env runners ran on |", "|---|--:|--:|--:|--:|---|"]
    for case, r in results.items():
        if "agent_steps_per_second" not in r:
            continue
        placement = "; ".join(" -> ".join(ips) for ips in r["placement"].values())
        each = ", ".join(f"{x:,}" for x in r.get("agent_steps_per_second_of_each_run", [round(r["agent_steps_per_second"])]))
        rows.append(f"| {case} | {r['agent_steps']:,} | {r['train_seconds']:.1f} | {r['agent_steps_per_second']:,.0f} | {each} | {placement} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    global STALL
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=81_920, help="agent-steps per case (default 81,920: 20 iterations with 4 robots)")
    parser.add_argument("--robots", type=int, default=ROBOTS)
    parser.add_argument("--kill-at", type=float, default=0.25, help="worker_lost: fraction of the budget at which the worker node is killed")
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES))
    parser.add_argument(
        "--repeats", type=int, default=3,
        help="runs of one_node and two_nodes, taken in turns; the table shows each case's fastest (default 3)",
    )
    parser.add_argument("--stall", type=float, default=STALL,
                        help=f"stop, saying so, when a training shows no progress for this many seconds (default {STALL:.0f})")
    parser.add_argument("--out", default="benchmarks/results/two_node_ray.json")
    args = parser.parse_args(argv)
    reason = rllib_netns.netns_unavailable()
    if reason:
        print(f"two_node_ray: {reason}", file=sys.stderr)
        return 2
    rllib_netns.exit_on_signals()  # SIGTERM and SIGHUP tear down as Ctrl-C does
    STALL = args.stall
    results, runs = {}, {}
    plain = [case for case in args.cases if case in ("one_node", "two_nodes")]
    for repeat in range(args.repeats if plain else 0):
        for case in plain:  # in turns, so that a burst of other load does not decide the ratio
            print(f"--- {case} (run {repeat + 1} of {args.repeats})", file=sys.stderr, flush=True)
            runs.setdefault(case, []).append(run_plain(case, args.steps, args.robots))
            print(json.dumps(runs[case][-1], indent=1), file=sys.stderr, flush=True)
    for case, done in runs.items():
        results[case] = {**max(done, key=lambda r: r["agent_steps_per_second"]), "agent_steps_per_second_of_each_run": [round(r["agent_steps_per_second"]) for r in done]}
    for case in [c for c in args.cases if c not in plain]:
        print(f"--- {case}", file=sys.stderr, flush=True)
        if case == "worker_lost":
            results[case] = run_worker_lost(args.steps, args.robots, args.kill_at)
        else:
            results[case] = run_head_lost(args.steps, args.robots)
        print(json.dumps(results[case], indent=1), file=sys.stderr, flush=True)
    report = {
        "date": time.strftime("%Y-%m-%d"), **_versions(), "cpus": os.cpu_count(), "repeats": args.repeats,
        "steps": args.steps, "robots": args.robots, "max_cycles": MAX_CYCLES, "env_runners": 2, "envs_per_runner": 2,
        "cases": results,
    }
    from marl.files import write_json

    write_json(Path(args.out), report)
    print(table(results))
    print(f"\nwritten {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
