"""Batched vector envs against the SuperSuit stack, and training throughput, in agent-steps per CPU-second.

Env alone (seeded random actions, what a learner sees through SB3's ``VecEnv``):

- ``floor`` (warehouse cases, and hide_and_seek_v1's): the vector env's own drive targets
  (hide-and-seek: drive velocities, with moves and turns only) replayed through bare Chipmunk
  calls into fresh arenas, the work no step of this design can skip
  (:mod:`benchmarks.speed.physics_floor`); every other figure is also printed as a
  fraction of it;

- ``batched``: ``vector_env(num_envs=K, ...)`` through :class:`policies.sb3_vec_env.SB3VectorEnv`;
- ``supersuit``: the same K envs as SuperSuit stacks them
  (``concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(parallel_env), K)``, the path
  ``SharedPPO`` took before the batched env and still takes for other PettingZoo envs).

- ``parallel_env`` (hide-and-seek only): one PettingZoo ``parallel_env`` stepped with action
  dicts, as a user steps it (the case of ``benchmarks/speed/throughput.py``: v0's quadrant, no
  preparation phase, so seekers move from the first step).

Training (``--train``): the README's main job (PPO, garment, 4 robots), IQL on the same env
and hide-and-seek PPO (``marl train``), each for ``--train-steps`` agent-steps on the batched
env, and the self-play recipe of :mod:`policies.hide_and_seek.selfplay` (state critic, 128 x 128 networks,
the first emergence design's settings) and the second design's recipe (``emergence_v2.RECIPE``
on hide_and_seek_v2, through its own training loop: the ladder and the seekers' pool, whose
raiders round boxes play from the start; its past seekers join only from the first snapshot at
2M agent-steps, so a shorter measurement does not include them); CPU time of the whole learner,
and the env's share of
it (the env alone's CPU time per agent-step times the agent-steps trained, over the training
CPU time). Every figure is CPU time of this process (``time.process_time``), so other load
on a shared machine does not enter it.

    python benchmarks/speed/vector_env.py [--steps 400] [--repeats 3] [--train] [--out benchmarks/results/vector_env.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np
from tqdm import tqdm

from envs import hide_and_seek_v0, hide_and_seek_v1, hide_and_seek_v2, warehouse_v0
from marl import chipmunk_helper
from marl.files import write_atomic
from physics_floor import measure as measure_floor  # a sibling: the script's folder is on sys.path
from physics_floor import measure_hide_and_seek as measure_hide_and_seek_floor

CASES = {
    "warehouse garment, 4 robots, 16 arenas": (warehouse_v0, {"layout": "garment", "n_robots": 4}, 16),
    "warehouse garment, 8 robots, 16 arenas": (warehouse_v0, {"layout": "garment", "n_robots": 8}, 16),
    "warehouse large, 32 robots, 4 arenas": (warehouse_v0, {"layout": "large", "n_robots": 32}, 4),
    "hide_and_seek quadrant, 2v2, 16 arenas": (hide_and_seek_v0, {}, 16),
    "hide_and_seek_v1 quadrant, 2v2, 16 arenas": (hide_and_seek_v1, {}, 16),
}
#: One parallel_env, stepped with action dicts: benchmarks/speed/throughput.py's hide-and-seek case.
PARALLEL_CASE = ("hide_and_seek quadrant, 2v2, one parallel_env", {"n_rays": 30, "prep_fraction": 0.0})


def _vec(module, kwargs, arenas, kind):
    from policies.ppo import make_vec_env
    from policies.sb3_vec_env import SB3VectorEnv

    if kind == "batched":
        return SB3VectorEnv(module.vector_env(num_envs=arenas, **kwargs))
    # the SuperSuit path of SharedPPO (without its VecMonitor, like the batched one here)
    return make_vec_env(partial(module.parallel_env, **kwargs), arenas, seed=0).venv


def env_rate(module, kwargs, arenas, kind, steps: int) -> float:
    """Agent-steps per CPU-second of one vector env under seeded random actions."""
    vec = _vec(module, kwargs, arenas, kind)
    vec.seed(0)
    vec.reset()
    space = vec.action_space
    space.seed(0)
    actions = [np.stack([space.sample() for _ in range(vec.num_envs)]) for _ in range(32)]
    for t in range(10):  # warm-up (kernels compiled, caches filled)
        vec.step_async(actions[t % 32])
        vec.step_wait()
    t0 = time.process_time()
    for t in tqdm(range(steps), desc=f"{kind}", unit="step", leave=False):
        vec.step_async(actions[t % 32])
        vec.step_wait()
    seconds = time.process_time() - t0
    vec.close()
    return vec.num_envs * steps / seconds


def parallel_rate(kwargs: dict, steps: int) -> float:
    """Agent-steps per CPU-second of one hide_and_seek_v0 ``parallel_env`` under seeded random action dicts."""
    env = hide_and_seek_v0.parallel_env(max_cycles=steps + 11, **kwargs)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    dicts = [dict(zip(env.possible_agents, rows)) for rows in rng.integers(0, env.action_space("hider_0").nvec, (steps + 10, 4, 5))]
    for actions in dicts[:10]:  # warm-up (kernels compiled)
        env.step(actions)
    t0 = time.process_time()
    for actions in tqdm(dicts[10:], desc="parallel_env", unit="step", leave=False):
        env.step(actions)
    return len(env.possible_agents) * steps / (time.process_time() - t0)


def selfplay_rate(steps: int) -> dict:
    """Agent-steps per CPU-second of the self-play recipe (policies.hide_and_seek.selfplay) training on hide_and_seek_v1."""
    from policies.hide_and_seek.schedules import schedules
    from policies.hide_and_seek.selfplay import SelfPlayConfig, base_envs, selfplay_model

    config = SelfPlayConfig()
    model, vec = selfplay_model(hide_and_seek_v1.parallel_env, config, seed=0)
    t0 = time.process_time()
    model.learn(steps, callback=schedules(config, steps, [], vec_envs=base_envs(vec)))
    seconds = time.process_time() - t0
    case = f"self-play recipe (policies.hide_and_seek.selfplay), hide_and_seek_v1 2v2, {config.n_envs} arenas x {config.n_steps} steps"
    return {"case": case, "arenas": config.n_envs, "agent_steps": int(model.num_timesteps),
            "train_cpu_s": seconds, "agent_steps_per_cpu_s": model.num_timesteps / seconds}  # fmt: skip


def selfplay_v2_rate(steps: int) -> dict:
    """Agent-steps per CPU-second of the emergence benchmark's second design (``emergence_v2.RECIPE`` on
    hide_and_seek_v2: the ladder, the seekers' pool with the raiders round boxes) from scratch,
    through its own training loop (:func:`policies.hide_and_seek.emergence.train`). Below the
    pool's first snapshot (``pool_snapshot_every``, 2M agent-steps) no past seeker plays."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository, for benchmarks.experiments
    from benchmarks.experiments.emergence_v2 import RECIPE, env_fn
    from policies.hide_and_seek.emergence import train

    with tempfile.TemporaryDirectory(prefix="bench-") as folder:
        train(folder, RECIPE, env_fn=env_fn, steps=steps, chunk=steps, seed=0)
        progress = json.loads((Path(folder) / "progress.json").read_text())
    case = f"emergence recipe, second design (emergence_v2.RECIPE), hide_and_seek_v2 2v2, {RECIPE.n_envs} arenas x {RECIPE.n_steps} steps"
    return {"case": case, "arenas": RECIPE.n_envs, "agent_steps": int(progress["agent_steps"]),
            "train_cpu_s": progress["train_cpu_seconds"], "agent_steps_per_cpu_s": progress["agent_steps"] / progress["train_cpu_seconds"]}  # fmt: skip


def train_rate(name: str, env: str, env_kwargs: dict, algo: str, steps: int, overrides: dict) -> dict:
    from marl.app.training import train
    from policies.training import TrainSpec

    spec = TrainSpec(env=env, env_kwargs=env_kwargs, algo=algo, steps=steps, train_overrides=overrides,
                     eval_episodes=1, gif_steps=0, checkpoint_every=steps)  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="bench-") as folder:
        t0 = time.process_time()
        metrics = train(spec, Path(folder) / "run", progress=True)
        total = time.process_time() - t0
    return {"case": name, "agent_steps": metrics["agent_steps"], "train_wall_s": metrics["train_seconds"],
            "train_cpu_s": metrics["train_cpu_seconds"], "cpu_s_with_eval": total,
            "agent_steps_per_cpu_s": metrics["agent_steps"] / metrics["train_cpu_seconds"],
            "evaluation": metrics["evaluation"]["table"]}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400, help="vector steps per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each measurement; the fastest counts")
    parser.add_argument("--train", action="store_true", help="also measure training throughput")
    parser.add_argument("--train-steps", type=int, default=200_000)
    parser.add_argument("--out", default="benchmarks/results/vector_env.json")
    args = parser.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    rows = []
    for name, (module, kwargs, arenas) in CASES.items():
        steps = args.steps if arenas * len(module.parallel_env(**kwargs).possible_agents) <= 64 else max(50, args.steps // 4)
        rates = {kind: max(env_rate(module, kwargs, arenas, kind, steps) for _ in range(args.repeats)) for kind in ("batched", "supersuit")}
        row = {"case": name, **rates, "ratio": rates["batched"] / rates["supersuit"]}
        if module is warehouse_v0:
            floor = measure_floor(kwargs, arenas, steps, args.repeats)
            row.update(floor=floor["floor"], floor_with_reads=floor["floor_with_reads"],
                       of_floor={kind: rates[kind] / floor["floor"] for kind in ("batched", "supersuit")})  # fmt: skip
        elif module is hide_and_seek_v1:  # its floor: moves and turns only, no preparation (physics_floor.py)
            floor = measure_hide_and_seek_floor(arenas, steps, args.repeats)
            row.update(floor=floor["floor"], batched_moves_only=floor["vector_env_recorded"],
                       of_floor={kind: rates[kind] / floor["floor"] for kind in ("batched", "supersuit")})  # fmt: skip
        rows.append(row)
        floor_note = f"  floor {row['floor']:>9,.0f}: batched {row['of_floor']['batched']:.2f} of it" if "floor" in row else ""
        print(f"{name:42s} batched {rates['batched']:>9,.0f}  supersuit {rates['supersuit']:>9,.0f}  x{row['ratio']:.2f}{floor_note}")
    name, kwargs = PARALLEL_CASE
    parallel = {"case": name, "parallel_env": max(parallel_rate(kwargs, 10 * args.steps) for _ in range(args.repeats))}
    print(f"{name:42s} {parallel['parallel_env']:>9,.0f}")
    training = []
    if args.train:
        warehouse = {"layout": "garment", "n_robots": 4, "max_cycles": 500, "slip": 0.1}
        plan = [
            ("ppo, warehouse garment 4 robots (the main job)", "warehouse", warehouse, "ppo", {"shaping": 0.02}),
            ("iql, warehouse garment 4 robots", "warehouse", warehouse, "iql", {"shaping": 0.02}),
            ("ppo, hide_and_seek quadrant 2v2", "hide_and_seek", {"layout": "quadrant"}, "ppo", {}),
        ]
        for name, env, kwargs, algo, overrides in plan:
            result = train_rate(name, env, kwargs, algo, args.train_steps, overrides)
            module = warehouse_v0 if env == "warehouse" else hide_and_seek_v1  # marl train's hide_and_seek is v1
            env_only = max(env_rate(module, {**kwargs, **overrides}, 16, "batched", 200) for _ in range(args.repeats))
            result["env_share"] = min(1.0, result["agent_steps"] / env_only / result["train_cpu_s"])
            training.append(result)
            print(f"{name:48s} {result['agent_steps_per_cpu_s']:>9,.0f} agent-steps / CPU-s, env {100 * result['env_share']:.0f}% of it")
        for rate, module in ((selfplay_rate, hide_and_seek_v1), (selfplay_v2_rate, hide_and_seek_v2)):
            result = rate(args.train_steps)
            env_only = max(env_rate(module, {}, result["arenas"], "batched", 200) for _ in range(args.repeats))
            result["env_share"] = min(1.0, result["agent_steps"] / env_only / result["train_cpu_s"])
            training.append(result)
            print(f"{result['case']:48s} {result['agent_steps_per_cpu_s']:>9,.0f} agent-steps / CPU-s, env {100 * result['env_share']:.0f}% of it")
    def of_floor(r, kind):
        return f" ({r['of_floor'][kind]:.2f})" if "of_floor" in r else ""

    table = ["| case | floor | batched (agent-steps / CPU-s; of the floor) | SuperSuit stack | batched / stack |",
             "| --- | ---: | ---: | ---: | ---: |"]  # fmt: skip
    table += [f"| {r['case']} | {r['floor']:,.0f} |" if "floor" in r else f"| {r['case']} | |" for r in rows]
    table = table[:2] + [
        f"{head} {r['batched']:,.0f}{of_floor(r, 'batched')} | {r['supersuit']:,.0f}{of_floor(r, 'supersuit')} | {r['ratio']:.2f} |"
        for head, r in zip(table[2:], rows)
    ]
    table += [f"| {parallel['case']} | | {parallel['parallel_env']:,.0f} (no vector env) | | |"]
    if training:
        table += ["", "| training | agent-steps / CPU-s | env share of training CPU |", "| --- | ---: | ---: |"]
        table += [f"| {r['case']} | {r['agent_steps_per_cpu_s']:,.0f} | {100 * r['env_share']:.0f}% |" for r in training]
    print("\n" + "\n".join(table))
    out = {"machine": platform.platform(), "python": platform.python_version(), "steps": args.steps,
           "chipmunk_helper": chipmunk_helper.available(),
           "repeats": args.repeats, "env": rows, "parallel_env": parallel, "training": training}  # fmt: skip
    write_atomic(args.out, lambda tmp: Path(tmp).write_text(json.dumps(out, indent=2)))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
