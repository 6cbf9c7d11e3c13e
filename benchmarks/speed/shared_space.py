"""One Pymunk space per arena, or K arenas in one space? The physics cost of each, measured.

Issue 13 asked which is faster for the batched vector env: K arenas that cannot touch may
share one Pymunk space (one ``cpSpaceStep`` per substep for all of them) or each keep its
own (K calls). This times the physics alone, with the warehouse's bodies and substeps:

- *separate*: K :class:`marl.arena.Arena` objects on the ``garment`` plan, ``--robots``
  robots each on its spawn cells;
- *shared*: one Arena on a plan that tiles K copies of ``garment`` (a wall column / row
  between copies, so robots of two copies never touch), with the same robots.

Each env step drives every robot with a seeded random velocity (``drive_with_velocity``),
runs the warehouse's 16 substeps (``move_substeps + settle_substeps``) and reads every
body's state once (``body_states``), as the batch stepper does. It also checks whether
arena 0 in the shared space plays the same trajectory to the bit as on its own (it cannot
be expected to: the broad phase orders contacts differently, and positions far from the
origin round differently).

    python benchmarks/speed/shared_space.py [--arenas 16 64] [--robots 4] [--steps 300]

Prints a table (microseconds of CPU per agent-step, fastest of ``--repeats``) and writes
``benchmarks/results/shared_space.json``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: benchmarks/<group>/<name>.py)
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from envs.warehouse.config import WarehouseConfig  # noqa: E402
from envs.warehouse import layouts as warehouse_layouts  # noqa: E402
from marl import floorplan  # noqa: E402
from marl.arena import Arena  # noqa: E402
from marl.files import write_json  # noqa: E402


def tiled_plan(plan: floorplan.FloorPlan, k: int) -> tuple[floorplan.FloorPlan, list[tuple[int, int]]]:
    """K copies of ``plan`` in a near-square grid with wall lines between them; each copy's (row, col) offset."""
    across = int(np.ceil(np.sqrt(k)))
    down = -(-k // across)
    wall_row = "#" * (across * (plan.width + 1) - 1)
    rows, offsets = [], []
    for i in range(down):
        if i:
            rows.append(wall_row)
        for row in plan.rows:
            rows.append("#".join([row] * across))
        for j in range(across):
            if len(offsets) < k:
                offsets.append((i * (plan.height + 1), j * (plan.width + 1)))
    return floorplan.parse(rows, name=f"{plan.name} x{k}", extra_chars=warehouse_layouts.CHARS), offsets


def build(cfg: WarehouseConfig, k: int, shared: bool) -> list[Arena]:
    plan = cfg.plan
    spawn = plan.cells(warehouse_layouts.ROBOT_SPAWN)[: cfg.n_robots]
    if not shared:
        arenas = [Arena(plan, dt=cfg.dt) for _ in range(k)]
        for arena in arenas:
            for cell in spawn:
                arena.add_agent(floorplan.cell_centre(cell), cfg.agent_spec)
        return arenas
    big, offsets = tiled_plan(plan, k)
    arena = Arena(big, dt=cfg.dt)
    for dr, dc in offsets:
        for r, c in spawn:
            arena.add_agent(floorplan.cell_centre((r + dr, c + dc)), cfg.agent_spec)
    return [arena]


def run(cfg: WarehouseConfig, k: int, shared: bool, steps: int, seed: int = 0) -> tuple[float, np.ndarray]:
    """CPU seconds per agent-step, and arena 0's robot positions (relative to its copy) after every step."""
    arenas = build(cfg, k, shared)
    substeps = cfg.move_substeps + cfg.settle_substeps
    speed = cfg.agent_spec.max_speed
    rng = np.random.default_rng(seed)
    n = cfg.n_robots
    angles = rng.uniform(0.0, 2.0 * np.pi, (steps, k * n))
    commands = speed * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    origin = np.array(arenas[0].positions()[:n])
    home = np.array(build(cfg, 1, False)[0].positions())
    track = np.empty((steps, n, 2))
    t0 = time.process_time()
    for t in range(steps):
        if shared:
            arena = arenas[0]
            arena.drive_with_velocity(commands[t])
            arena.step(substeps)
            states, _ = arena.body_states()
            track[t] = states[:n, :2]
        else:
            for a, arena in enumerate(arenas):
                arena.drive_with_velocity(commands[t, a * n : (a + 1) * n])
                arena.step(substeps)
                states, _ = arena.body_states()
                if a == 0:
                    track[t] = states[:, :2]
    seconds = time.process_time() - t0
    return seconds / (steps * k * n), track - origin + home


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arenas", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--robots", type=int, default=4)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "shared_space.json"))
    args = parser.parse_args(argv)
    cfg = WarehouseConfig(layout="garment", n_robots=args.robots)
    rows = []
    for k in args.arenas:
        best = {}
        for shared in (False, True):
            times = []
            for _ in range(args.repeats):
                seconds, track = run(cfg, k, shared, args.steps)
                times.append(seconds)
            best[shared] = (min(times), track)
        same = bool(np.array_equal(best[False][1], best[True][1]))
        gap = float(np.abs(best[False][1] - best[True][1]).max())
        rows.append({"arenas": k, "robots": args.robots, "separate_us": 1e6 * best[False][0], "shared_us": 1e6 * best[True][0],
                     "arena0_same_to_the_bit": same, "arena0_largest_gap_m": gap})  # fmt: skip
    print("\n| arenas x robots | separate spaces (us / agent-step) | one shared space | shared / separate | arena 0 the same to the bit | largest gap (m) |")
    print("| --- | ---: | ---: | ---: | --- | ---: |")
    for r in rows:
        print(f"| {r['arenas']} x {r['robots']} | {r['separate_us']:.1f} | {r['shared_us']:.1f} | {r['shared_us'] / r['separate_us']:.2f} "
              f"| {'yes' if r['arena0_same_to_the_bit'] else 'no'} | {r['arena0_largest_gap_m']:.2g} |")  # fmt: skip
    write_json(args.out, {"steps": args.steps, "repeats": args.repeats, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
