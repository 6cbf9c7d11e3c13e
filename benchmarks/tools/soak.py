"""A random soak of both envs with invariants checked after every step (a benchmark: not run by CI).

Seeded random actions, ``--steps`` agent-steps in all (default 1,000,000: half on the
warehouse, a sixth on each hide-and-seek version), over a rotation of configurations
(layouts, fleet and team sizes, discrete and continuous warehouse actions, v1's random
doors and door curriculum). After every step:

- every observation lies in its space (``observation_space(agent).contains``);
- warehouse: parts are conserved (parts picked = parts delivered + parts carried, and
  deliveries never fall); every robot centre is inside the arena and out of every wall,
  and no robot sinks more than half its radius into a wall;
- hide-and-seek: a locked box neither moves nor turns (more than 1 mm / 1 mrad) while it
  stays locked, nor in the step in which it is locked (the lock rule: a lock freezes the box
  where it is at the start of its step); frozen seekers (preparation) do not move (more than 1 mm); every agent and
  box centre is inside the arena and out of every wall.

Each violation is counted by kind, with the first few examples (config, seed, step, size).

    python benchmarks/tools/soak.py [--steps 1000000] [--seed 0]

Prints a table and writes ``benchmarks/results/soak.json``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections import Counter, defaultdict
from functools import partial
from pathlib import Path

import numpy as np
from tqdm import tqdm

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: benchmarks/<group>/<name>.py)
sys.path.insert(0, str(ROOT))

from envs import hide_and_seek_v0, hide_and_seek_v1, hide_and_seek_v2, warehouse_v0  # noqa: E402
from marl.files import write_json  # noqa: E402

WAREHOUSE_CONFIGS = [
    {"layout": "garment", "n_robots": 4},
    {"layout": "garment", "n_robots": 12, "slip": 0.2},
    {"layout": "tiny", "n_robots": 5},
    {"layout": "large", "n_robots": 16},
    {"layout": "garment", "n_robots": 8, "continuous": True},
    {"layout": "tiny", "n_robots": 3, "continuous": True},
]
HIDE_AND_SEEK_CONFIGS = {
    hide_and_seek_v0: [
        {"layout": "quadrant"},
        {"layout": "quadrant", "n_hiders": 2, "n_seekers": 3, "n_boxes": 4, "prep_fraction": 0.2, "max_cycles": 47},
        {"layout": "rooms", "n_hiders": 3, "n_seekers": 2, "n_boxes": 3},
    ],
    hide_and_seek_v1: [
        {"layout": "quadrant"},
        {"layout": "quadrant", "n_hiders": 2, "n_seekers": 3, "n_boxes": 4, "prep_fraction": 0.2, "max_cycles": 47, "hider_spawn": "room"},
        {"layout": "quadrant", "random_doors": True, "box_at_door_probability": 0.5},
        {"layout": "rooms", "n_hiders": 3, "n_seekers": 2, "n_boxes": 3},
    ],
    hide_and_seek_v2: [  # the ladder's rungs: a plank started at the door, a hider behind it
        {"layout": "quadrant"},
        {"layout": "quadrant", "box_at_door_probability": 1.0, "box_door_distance": 0.6, "hider_behind_box_probability": 1.0,
         "hider_room_probability": 1.0},
        {"layout": "quadrant", "n_hiders": 2, "n_seekers": 3, "n_boxes": 4, "random_doors": True},
    ],
}

LOCK_TOLERANCE = 1e-3  # m and rad
FREEZE_TOLERANCE = 1e-3  # m


class Violations:
    def __init__(self):
        self.counts: Counter = Counter()
        self.examples: dict[str, list] = defaultdict(list)

    def add(self, kind: str, **where) -> None:
        self.counts[kind] += 1
        if len(self.examples[kind]) < 5:
            self.examples[kind].append({k: (round(float(v), 4) if isinstance(v, (float, np.floating)) else v) for k, v in where.items()})


def wall_clearance(boxes: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest static rectangle (0 inside one)."""
    x0, y0, x1, y1 = boxes.T
    dx = np.maximum(np.maximum(x0[None] - points[:, :1], 0.0), points[:, :1] - x1[None])
    dy = np.maximum(np.maximum(y0[None] - points[:, 1:], 0.0), points[:, 1:] - y1[None])
    return np.hypot(dx, dy).min(axis=1)


def check_in_arena(env, points, what, config, seed, step, out: Violations, radii=None) -> None:
    plan = env.plan
    outside = ~((points > 0) & (points < [plan.width, plan.height])).all(axis=1)
    if outside.any():
        out.add(f"{what} outside the arena", config=config, seed=seed, step=step, where=points[outside][0].tolist())
    clearance = wall_clearance(env.arena.static_boxes, points)
    inside = clearance <= 0.0
    if inside.any():
        out.add(f"{what} centre in a wall", config=config, seed=seed, step=step, where=points[inside][0].tolist())
    if radii is not None:
        deep = clearance - radii < -0.5 * radii
        if deep.any():
            out.add(f"{what} more than half its radius in a wall", config=config, seed=seed, step=step,
                    depth=float(-(clearance - radii)[deep].max()))


def soak_warehouse(budget: int, seed: int, out: Violations, bar) -> int:
    done, k = 0, 0
    while done < budget:
        config = WAREHOUSE_CONFIGS[k % len(WAREHOUSE_CONFIGS)]
        name = str(config)
        env = warehouse_v0.parallel_env(max_cycles=300, **config)
        episode_seed = seed + k
        k += 1
        rng = np.random.default_rng(episode_seed)
        observations, _ = env.reset(seed=episode_seed)
        space = env.observation_space(env.possible_agents[0])
        deliveries, step = 0, 0
        while env.agents and done < budget:
            if env.config.continuous:
                actions = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
            else:
                actions = {a: int(rng.integers(5)) for a in env.agents}
            observations, _, _, _, infos = env.step(actions)
            step += 1
            done += len(actions)
            bar.update(len(actions))
            if not all(space.contains(o) for o in observations.values()):
                out.add("warehouse observation outside its space", config=name, seed=episode_seed, step=step)
            kpis = env.kpis()
            if env.parts_picked != kpis["deliveries"] + sum(env.loaded) or kpis["deliveries"] < deliveries:
                out.add("warehouse parts not conserved", config=name, seed=episode_seed, step=step)
            deliveries = kpis["deliveries"]
            check_in_arena(env, env.robot_positions, "robot", name, episode_seed, step, out, env.arena.radii)
        env.close()
    return k


def soak_hide_and_seek(version, budget: int, seed: int, out: Violations, bar) -> int:
    done, k = 0, 0
    configs = HIDE_AND_SEEK_CONFIGS[version]
    while done < budget:
        config = configs[k % len(configs)]
        name = str(config)
        env = version.parallel_env(**config)
        episode_seed = seed + k
        k += 1
        rng = np.random.default_rng(episode_seed)
        observations, _ = env.reset(seed=episode_seed)
        space = env.observation_space(env.possible_agents[0])
        seekers = ~np.asarray(env.is_hider)
        locks_before = list(env.box_locks)
        boxes_before = np.column_stack([env.box_positions, env.box_angles]) if len(locks_before) else np.zeros((0, 3))
        agents_before = env.agent_positions
        nvec = env.action_space(env.possible_agents[0]).nvec
        step = 0
        while env.agents and done < budget:
            frozen = env.in_preparation
            actions = {a: rng.integers(0, nvec) for a in env.agents}
            observations, _, _, _, infos = env.step(actions)
            step += 1
            done += len(actions)
            bar.update(len(actions))
            if not all(space.contains(o) for o in observations.values()):
                out.add("hide-and-seek observation outside its space", config=name, seed=episode_seed, step=step)
            locks = list(env.box_locks)
            boxes = np.column_stack([env.box_positions, env.box_angles]) if len(locks) else np.zeros((0, 3))
            for b, (was, now) in enumerate(zip(locks_before, locks)):
                # Locked at the end of this step and not relocked by the other team: the lock rule
                # freezes a box where it is at the start of the step in which it is locked, so a
                # box locked in this step must not have moved either (docs/envs/hide_and_seek.md).
                if now is not None and was in (None, now):
                    moved = float(np.hypot(*(boxes[b, :2] - boxes_before[b, :2])))
                    turned = float(abs(boxes[b, 2] - boxes_before[b, 2]))
                    if moved > LOCK_TOLERANCE or turned > LOCK_TOLERANCE:
                        out.add("locked box moved or turned", config=name, seed=episode_seed, step=step, moved=moved, turned=turned)
            agents = env.agent_positions
            if frozen and env.in_preparation:
                shoved = np.hypot(*(agents[seekers] - agents_before[seekers]).T)
                if shoved.max(initial=0.0) > FREEZE_TOLERANCE:
                    out.add("frozen seeker moved", config=name, seed=episode_seed, step=step, moved=float(shoved.max()))
            check_in_arena(env, agents, "agent", name, episode_seed, step, out)
            if len(boxes):
                check_in_arena(env, boxes[:, :2], "box", name, episode_seed, step, out)
            locks_before, boxes_before, agents_before = locks, boxes, agents
        env.close()
    return k


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000, help="agent-steps in all: half warehouse, a sixth per hide-and-seek version")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "soak.json"))
    args = parser.parse_args()
    rows = {}
    soaks = (
        ("warehouse_v0", soak_warehouse, args.steps // 2),
        ("hide_and_seek_v0", partial(soak_hide_and_seek, hide_and_seek_v0), args.steps // 6),
        ("hide_and_seek_v1", partial(soak_hide_and_seek, hide_and_seek_v1), args.steps // 6),
        ("hide_and_seek_v2", partial(soak_hide_and_seek, hide_and_seek_v2), args.steps - args.steps // 2 - 2 * (args.steps // 6)),
    )
    for env_name, soak, budget in soaks:
        out = Violations()
        t0 = time.perf_counter()
        with tqdm(total=budget, desc=f"soak {env_name}", unit="agent-step") as bar:
            episodes = soak(budget, args.seed, out, bar)
        rows[env_name] = {"agent_steps": budget, "episodes": episodes, "seconds": round(time.perf_counter() - t0, 1),
                          "violations": dict(out.counts), "examples": dict(out.examples)}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    write_json(args.out, {"commit": commit, "seed": args.seed, "envs": rows})
    print("\n| env | agent-steps | episodes | violations | seconds |\n| --- | --- | --- | --- | --- |")
    for name, r in rows.items():
        v = ", ".join(f"{kind}: {n}" for kind, n in sorted(r["violations"].items())) or "0"
        print(f"| {name} | {r['agent_steps']:,} | {r['episodes']} | {v} | {r['seconds']:.0f} |")


if __name__ == "__main__":
    main()
