"""Learning quality and training throughput: the learners against random play and the exact optimum.

Runs, each through the same code as ``marl train`` (run folders under ``--out``):

- warehouse ``garment``, 4 robots, 500 steps per episode: random, IQL and PPO,
  ``--warehouse-steps`` agent-steps each (default 500k); deliveries per
  episode as a share of the upper reference (robots x single-robot optimum);
- hide-and-seek ``quadrant``, 2 v 2: PPO self-play for ``--hs-steps``
  agent-steps (default 1M); the hidden fraction over training, and trained
  hiders vs random seekers / random hiders vs trained seekers / random vs random;
- training throughput: agent-steps per CPU-second of each training loop and the share of
  that time spent stepping the env (the env alone, timed on the same number
  of agent-steps under random actions).

Writes ``learning.json``, ``learning_curves.png`` and the run folders into
``--out``, and replaces the "Learning" section of ``docs/benchmarks.md``.

    python benchmarks/experiments/learning.py [--warehouse-steps 500000] [--hs-steps 1000000] [--out benchmarks/results/learning]
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import time
from pathlib import Path

import numpy as np

from marl import plots
from marl.files import read_json, write_json
from marl.app.training import train
from policies.training import TrainSpec

WAREHOUSE = {"layout": "garment", "n_robots": 4, "max_cycles": 500, "slip": 0.1}
HIDE_AND_SEEK = {"layout": "quadrant", "n_hiders": 2, "n_seekers": 2, "n_boxes": 2, "max_cycles": 240}
SECTION_START, SECTION_END = "<!-- learning:start -->", "<!-- learning:end -->"


def env_seconds_per_agent_step(spec: TrainSpec, agent_steps: int = 20_000, n_envs: int = 16) -> float:
    """CPU time of the training env alone, per agent-step, under seeded random actions: the
    batched vector env the learners train on (``n_envs`` arenas, their default), else the
    parallel env."""
    vector_env_fn = spec.vector_env_fn()
    if vector_env_fn is not None:
        venv = vector_env_fn(n_envs)
        venv.action_space.seed(0)
        venv.reset(seed=0)
        steps, t0 = 0, time.process_time()
        while steps < agent_steps:
            venv.step(venv.action_space.sample())
            steps += venv.num_envs
        seconds = time.process_time() - t0
        venv.close()
        return seconds / steps
    from policies.random_policy import RandomPolicy

    env = spec.env_fn(train=True)()
    policy = RandomPolicy(env, seed=0)
    observations, _ = env.reset(seed=0)
    steps, t0 = 0, time.process_time()
    while steps < agent_steps:
        if not env.agents:
            observations, _ = env.reset()
        actions = policy.act(observations)
        observations, *_ = env.step(actions)
        steps += len(actions)
    return (time.process_time() - t0) / steps


def run_training(name: str, spec: TrainSpec, out: Path) -> dict:
    folder = out / name
    if folder.exists():
        shutil.rmtree(folder)
    metrics = train(spec, folder, progress=True)
    cpu = metrics["train_cpu_seconds"]  # the training loop alone (rollouts and updates, no evaluation)
    metrics["env_share_of_cpu"] = env_seconds_per_agent_step(spec) * metrics["agent_steps"] / max(cpu, 1e-9)
    metrics["agent_steps_per_cpu_second"] = metrics["agent_steps"] / max(cpu, 1e-9)
    return metrics


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--warehouse-steps", type=int, default=500_000)
    parser.add_argument("--hs-steps", type=int, default=1_000_000)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="benchmarks/results/learning")
    parser.add_argument("--docs", default="docs/benchmarks.md")
    parser.add_argument("--skip-hide-and-seek", action="store_true")
    parser.add_argument("--from-json", action="store_true", help="redraw the picture and the docs section from --out/learning.json, no training")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.from_json:
        results = read_json(out / "learning.json", "--from-json")
        _plot(results, out / "learning_curves.png")
        _replace_section(Path(args.docs), _markdown(results, args))
        return 0

    results: dict = {"python": platform.python_version(), "machine": platform.machine(), "date": time.strftime("%Y-%m-%d"),
                     "load_average": round(os.getloadavg()[0], 1), "runs": {}}  # fmt: skip
    for algo in ("iql", "ppo"):
        spec = TrainSpec(
            env="warehouse", env_kwargs=dict(WAREHOUSE), algo=algo, seed=args.seed, steps=args.warehouse_steps,
            train_overrides={"shaping": 0.02}, eval_episodes=args.eval_episodes,
        )
        results["runs"][f"warehouse-{algo}"] = run_training(f"warehouse-{algo}", spec, out)
    if not args.skip_hide_and_seek:
        spec = TrainSpec(env="hide_and_seek_v0", env_kwargs=dict(HIDE_AND_SEEK), algo="ppo", seed=args.seed,
                         steps=args.hs_steps, eval_episodes=args.eval_episodes)
        results["runs"]["hide_and_seek-ppo"] = run_training("hide_and_seek-ppo", spec, out)

    write_json(out / "learning.json", results)
    _plot(results, out / "learning_curves.png")
    section = _markdown(results, args)
    print("\n" + section)
    _replace_section(Path(args.docs), section)
    print(f"\nwrote {out}/learning.json, {out}/learning_curves.png and the Learning section of {args.docs}")
    return 0


def _plot(results: dict, path: Path) -> None:
    series, refs = {}, {}
    for name, m in results["runs"].items():
        xs = [r["agent_steps"] for r in m["curve"]]
        key = "deliveries" if name.startswith("warehouse") else "hidden_fraction"
        series[f"{name}: {key.replace('_', ' ')}"] = (xs, [r[key] for r in m["curve"]])
        if name.startswith("warehouse"):
            ev = m["evaluation"]
            refs[f"{name}: deliveries: upper reference"] = ev["upper_reference"]["deliveries_per_episode"]
            refs[f"{name}: deliveries: random"] = ev["rows"]["random"]["deliveries_per_episode"]
    plots.learning_curve(path, series, "marl-arena learning benchmark (training curves)", refs)


def _markdown(results: dict, args) -> str:
    lines = [SECTION_START, "## Learning", "", f"`python benchmarks/experiments/learning.py --warehouse-steps {args.warehouse_steps} --hs-steps {args.hs_steps} --eval-episodes {args.eval_episodes}` "
             f"(seed {args.seed}; 2-core machine, Python {results['python']}{_when(results)}). Curves: `{args.out}/learning_curves.png`. "
             "Throughput is agent-steps per CPU-second of the training loop (rollouts and updates; `metrics.json`'s `train_cpu_seconds`), "
             "the env share its env alone (the batched vector env under random actions) over that.", ""]
    wh = {k: v for k, v in results["runs"].items() if k.startswith("warehouse")}
    if wh:
        any_run = next(iter(wh.values()))
        ref = any_run["evaluation"]["upper_reference"]["deliveries_per_episode"]
        random_row = any_run["evaluation"]["rows"]["random"]
        lines += ["### Warehouse `garment`, 4 robots, 500 steps per episode", "",
                  "| policy | agent-steps | deliveries / episode | share of upper reference | collisions / 1,000 steps | train agent-steps / CPU-s | env share of training CPU |",
                  "| --- | --- | --- | --- | --- | --- | --- |",
                  f"| random | - | {random_row['deliveries_per_episode']:.1f} | {100 * random_row['deliveries_per_episode'] / ref:.0f}% | {random_row['collisions_per_1000_steps']:.0f} | - | - |"]
        for name, m in wh.items():
            row = m["evaluation"]["rows"][f"trained ({name.split('-')[1]})"]
            lines.append(f"| {name.split('-')[1]} | {m['agent_steps']:,} | {row['deliveries_per_episode']:.1f} | {100 * row['deliveries_per_episode'] / ref:.0f}% | "
                         f"{row['collisions_per_1000_steps']:.0f} | {_rate(m):,.0f} | {100 * m['env_share_of_cpu']:.0f}% |")
        planner = any_run["evaluation"]["rows"].get("value iteration (each robot alone)")
        if planner:
            lines.append(f"| value iteration (each robot alone, no congestion model) | - | {planner['deliveries_per_episode']:.1f} | "
                         f"{100 * planner['deliveries_per_episode'] / ref:.0f}% | {planner['collisions_per_1000_steps']:.0f} | - | - |")
        lines += [f"| upper reference (4 x single-robot optimum) | - | {ref:.1f} | 100% | - | - | - |", ""]
        fleet = any_run["evaluation"]["rows"].get("fleet planner (cooperative A*)")
        if fleet:
            lines.insert(-2, f"| fleet planner (cooperative A*) | - | {fleet['deliveries_per_episode']:.1f} | "
                         f"{100 * fleet['deliveries_per_episode'] / ref:.0f}% | {fleet['collisions_per_1000_steps']:.0f} | - | - |")  # fmt: skip
        verdicts = []
        for name, target in (("ppo", 85), ("iql", 30)):
            m = wh.get(f"warehouse-{name}")
            if m:
                share = 100 * m["evaluation"]["rows"][f"trained ({name})"]["deliveries_per_episode"] / ref
                verdicts.append(f"{name.upper()} {share:.0f}% (target >= {target}%: {'met' if share >= target else 'NOT met'})")
        lines += [f"Targets (PPO: issue 13's >= 85%, IQL: issue 5's): {'; '.join(verdicts)}; random {100 * random_row['deliveries_per_episode'] / ref:.0f}%.", ""]
    hs = results["runs"].get("hide_and_seek-ppo")
    if hs:
        lines += ["### Hide-and-seek v0 `quadrant`, 2 v 2, PPO self-play", "",
                  f"{hs['agent_steps']:,} agent-steps at {_rate(hs):,.0f} agent-steps per CPU-second of training (env share {100 * hs['env_share_of_cpu']:.0f}%).", "",
                  "| hiders vs seekers | hidden fraction | box movement in prep (m) | grabs H / S | locks H / S |", "| --- | --- | --- | --- | --- |"]
        for name, s in hs["evaluation"]["rows"].items():
            se = f" ± {s['hidden_fraction_se']:.2f}" if "hidden_fraction_se" in s else ""
            lines.append(f"| {name} | {s['hidden_fraction']:.2f}{se} | {s['box_movement_prep']:.2f} | {s['grabs_hider']:.1f} / {s['grabs_seeker']:.1f} | {s['locks_hider']:.1f} / {s['locks_seeker']:.1f} |")
        rows = hs["evaluation"]["rows"]
        base = rows["random vs random"]["hidden_fraction"]
        hiders = rows["trained vs random"]["hidden_fraction"]
        seekers = rows["random vs trained"]["hidden_fraction"]
        lines += ["", f"Against random opponents ({hs['evaluation']['rows']['random vs random']['episodes']} episodes each): trained hiders "
                  f"keep the hiders hidden {hiders:.2f} of the play phase against {base:.2f} for random hiders "
                  f"({hiders - base:+.2f}); trained seekers take it to {seekers:.2f} ({seekers - base:+.2f})."]
        curve = [r["hidden_fraction"] for r in hs["curve"]]
        if len(curve) >= 5:
            marks = ", ".join(f"{np.mean(part):.2f}" for part in np.array_split(np.array(curve), 5))
            lines += ["", f"Hidden fraction over training (means of consecutive fifths of the training episodes): {marks}."]
        lines.append("")
    lines.append(SECTION_END)
    return "\n".join(lines)


def _when(results: dict) -> str:
    if "date" not in results:
        return ""
    return f", {results['date']}, load average {results['load_average']} at the start"


def _rate(metrics: dict) -> float:
    """Agent-steps per CPU-second of training (older results: per wall-clock second)."""
    return metrics.get("agent_steps_per_cpu_second", metrics["agent_steps_per_second"])


def _replace_section(docs: Path, section: str) -> None:
    text = docs.read_text() if docs.exists() else "# Benchmarks\n"
    pattern = re.compile(re.escape(SECTION_START) + ".*?" + re.escape(SECTION_END), re.S)
    text = pattern.sub(lambda _: section, text) if pattern.search(text) else text.rstrip() + "\n\n" + section + "\n"
    from marl.files import write_atomic

    write_atomic(docs, lambda tmp: Path(tmp).write_text(text))


if __name__ == "__main__":
    raise SystemExit(main())
