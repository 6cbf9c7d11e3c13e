"""Env throughput against the bare-Pymunk limit, in one run.

For each case: the full env (actions parsed, physics, rewards, all
observations) under seeded random actions, and a bare loop over the *same*
Pymunk bodies with the same substeps per env step and the least Python a
controller needs (read positions, move the control bodies, step). Each env
runs twice: with its compiled kernels (numba) and through the numpy
reference that runs where numba cannot be imported. The scaling case runs
the warehouse on ``large`` with 1 to 96 robots (compiled kernels and the bare
loop at each size) for the cost per agent-step as the fleet grows. Each case runs ``--repeats`` times
in a row and every loop keeps its fastest run (least CPU time), so a burst
of other work on a shared machine does not decide the ratio. Reports
env-steps per second, agent-steps per CPU-second (``time.process_time``)
and the env / bare ratio; prints a table and writes JSON (with every run's
CPU seconds).

    python benchmarks/speed/throughput.py [--steps 5000] [--repeats 3] [--cases warehouse hide_and_seek scaling]
                                    [--out benchmarks/results/throughput.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from marl.files import write_atomic


@dataclass
class Measurement:
    case: str
    loop: str  # "env", "env, numpy only" or "bare pymunk"
    agents: int
    steps: int
    wall_s: float
    cpu_s: float

    @property
    def env_steps_per_s(self) -> float:
        return self.steps / self.wall_s

    @property
    def agent_steps_per_cpu_s(self) -> float:
        return self.agents * self.steps / self.cpu_s

    @property
    def us_per_agent_step(self) -> float:
        return 1e6 * self.cpu_s / (self.agents * self.steps)


def timed(case: str, loop: str, agents: int, steps: int, body: Callable[[], None]) -> Measurement:
    wall, cpu = time.perf_counter(), time.process_time()
    body()
    return Measurement(case, loop, agents, steps, time.perf_counter() - wall, time.process_time() - cpu)


def time_env(case: str, env, action_dicts: list[dict], loop: str = "env", seed: int = 0) -> Measurement:
    """Time ``env.step`` over the prepared action dicts from ``reset(seed)``.

    One untimed reset and step first, so loading (or compiling) kernels is not timed.
    """
    env.reset(seed=seed)
    env.step(action_dicts[0])
    env.reset(seed=seed)

    def run_env() -> None:
        for actions in tqdm(action_dicts, desc=f"{case} ({loop})", unit="step", leave=False):
            env.step(actions)

    return timed(case, loop, len(env.possible_agents), len(action_dicts), run_env)


# --- warehouse_v0 --------------------------------------------------------------------------


def warehouse_case(steps: int, n_robots: int = 8, layout: str = "garment", numpy_too: bool = True) -> list[Measurement]:
    from envs import warehouse_v0

    case = f"warehouse_v0 {layout}, {n_robots} robots"
    env = warehouse_v0.parallel_env(layout=layout, n_robots=n_robots, max_cycles=steps + 1)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    action_rows = rng.integers(0, 5, size=(steps, n_robots))
    action_dicts = [dict(zip(env.possible_agents, row.tolist())) for row in action_rows]

    measurements = []
    if env.use_compiled:
        measurements.append(time_env(case, env, action_dicts))
        env.use_compiled = False
    if numpy_too or not measurements:
        measurements.append(time_env(case, env, action_dicts, "env, numpy only"))

    # The bare loop: same arena (static boxes, bodies, joints), same substeps.
    env.reset(seed=0)
    arena, cfg = env.arena, env.config
    space, dt = arena.space, arena.dt
    controls = arena.controls
    substeps = cfg.move_substeps + cfg.settle_substeps
    offsets = np.array([(0, 0), (0, -1), (0, 1), (-1, 0), (1, 0)], dtype=np.float64)

    def run_bare() -> None:
        for row in tqdm(action_rows, desc=f"{case} (bare)", unit="step", leave=False):
            centres = np.floor(arena.body_states()[0][:, :2]) + 0.5  # one batch read, as the env does
            for control, target in zip(controls, (centres + offsets[row]).tolist()):
                control.position = target
            for _ in range(substeps):
                space.step(dt)

    return measurements + [timed(case, "bare pymunk", n_robots, steps, run_bare)]


# --- hide_and_seek_v0 ------------------------------------------------------------------------


def hide_and_seek_case(steps: int, layout: str = "quadrant") -> list[Measurement]:
    """2 hiders + 2 seekers, 2 boxes, 30 rays each, line of sight on, no preparation phase.

    The bare loop steps the same Pymunk bodies (agents, boxes, their joints) with
    the same substeps and reads agent and box states, with no sensing at all.
    """
    from envs import hide_and_seek_v0

    n_agents = 4
    case = f"hide_and_seek_v0 {layout}, 2v2"
    env = hide_and_seek_v0.parallel_env(
        layout=layout, n_hiders=2, n_seekers=2, n_boxes=2, n_rays=30, prep_fraction=0.0, max_cycles=steps + 1
    )
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    action_rows = rng.integers(0, [3, 3, 3, 2, 2], size=(steps, n_agents, 5))
    action_dicts = [dict(zip(env.possible_agents, rows)) for rows in action_rows]

    measurements = []
    if getattr(env, "use_compiled", False):  # the compiled senses (absent before issue 13)
        measurements.append(time_env(case, env, action_dicts))
        env.use_compiled = False
    measurements.append(time_env(case, env, action_dicts, "env, numpy only" if measurements else "env"))

    env.reset(seed=0)
    arena, cfg = env.arena, env.config
    space, dt = arena.space, arena.dt
    bodies, controls, boxes = arena.bodies, arena.controls, arena.box_bodies
    velocities = ((action_rows[:, :, :2] - 1) * cfg.max_speed).tolist()

    def run_bare() -> None:
        for row in tqdm(velocities, desc=f"{case} (bare)", unit="step", leave=False):
            [tuple(b.position) for b in boxes]
            for body, control, v in zip(bodies, controls, row):
                control.position = body.position
                control.velocity = v
            for _ in range(cfg.substeps):
                space.step(dt)

    bare_m = timed(case, "bare pymunk", n_agents, steps, run_bare)
    return measurements + [bare_m]


# --- scaling: warehouse_v0 on `large`, 1 to 96 robots ------------------------------------------

#: Fleet sizes of the scaling case.
SCALING_ROBOTS = (1, 2, 4, 8, 16, 32, 48, 64, 96)


def scaling_case(steps: int) -> list[Measurement]:
    """The warehouse on ``large`` at every size of :data:`SCALING_ROBOTS`, compiled kernels and bare loop.

    Each size runs about the same number of agent-steps (``8 * steps``, between 100 and
    ``2 * steps`` env steps), so the small fleets are not timed on a few hundred microseconds.
    """
    measurements = []
    for n in tqdm(SCALING_ROBOTS, desc="scaling", unit="fleet", leave=False):
        measurements += warehouse_case(min(max(100, 8 * steps // n), 2 * steps), n_robots=n, layout="large", numpy_too=False)
    return measurements


#: Every case the benchmark runs; each returns env measurements, each case's bare loop last.
CASES: dict[str, Callable[[int], list[Measurement]]] = {
    "warehouse": warehouse_case,
    "hide_and_seek": hide_and_seek_case,
    "scaling": scaling_case,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="env steps per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each case; each loop keeps its fastest")
    parser.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    parser.add_argument("--out", default="benchmarks/results/throughput.json")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats: must be at least 1, got {args.repeats}")

    rows = []
    for name in args.cases:
        runs = [CASES[name](args.steps) for _ in range(args.repeats)]
        per_loop = list(zip(*runs))  # per loop, its measurement in every run
        fastest = [min(ms, key=lambda m: m.cpu_s) for ms in per_loop]
        bare = {m.case: m for m in fastest if m.loop == "bare pymunk"}
        for m, all_runs in zip(fastest, per_loop):
            rows.append(
                {
                    **asdict(m),
                    "env_steps_per_s": m.env_steps_per_s,
                    "agent_steps_per_cpu_s": m.agent_steps_per_cpu_s,
                    "us_per_agent_step": m.us_per_agent_step,
                    "env_over_bare": m.agent_steps_per_cpu_s / bare[m.case].agent_steps_per_cpu_s,
                    "cpu_s_of_every_run": [r.cpu_s for r in all_runs],
                }
            )

    header = (
        f"{'case':<34} {'loop':<16} {'env-steps/s':>12} {'agent-steps/CPU-s':>18} {'us/agent-step':>14} {'env/bare':>9}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['case']:<34} {r['loop']:<16} {r['env_steps_per_s']:>12,.0f} "
            f"{r['agent_steps_per_cpu_s']:>18,.0f} {r['us_per_agent_step']:>14.2f} {r['env_over_bare']:>9.2f}"
        )
    result = {
        "benchmark": "throughput",
        "python": platform.python_version(),
        "machine": platform.machine(),
        "steps": args.steps,
        "repeats": args.repeats,
        "rows": rows,
    }
    write_atomic(args.out, lambda tmp: Path(tmp).write_text(json.dumps(result, indent=2) + "\n"))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
