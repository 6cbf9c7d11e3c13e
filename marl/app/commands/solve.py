"""``marl solve``: solve a grid world, or an env that has an exact solution, exactly.

``marl solve SPEC.toml|NAME [--method vi|pi] [--json] [--plot FILE.png]`` loads a grid
world (a TOML spec, or the name of a shipped example: ``classic``, ``pit``,
``two_exits``), solves it and prints the value table and the policy as arrows; ``--json``
prints ``{"values": [[...]], "policy": [[...]], "iterations": N, "method": ...}``
instead (``null`` for walls; a terminal shows its own value and a ``null`` action).

``marl solve ENV [options]`` runs the exact solution of a registered env that has one (its
entry's ``solver``, e.g. ``marl solve warehouse --layout garment``: the one-robot MDP, V(start),
the optimal delivery cycle and a value map, default under the git-ignored ``runs/solve/``).
The env declares the options; this command offers them as flags and prints what it returns.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from envs import registry
from marl import gridworld
from marl.app import options
from marl.valuemap import Panel, save_value_map

METHODS = {"vi": "value iteration", "pi": "policy iteration"}

#: Where an env's solution writes its value map without ``--plot`` (relative to the current folder).
PLOT_FOLDER = "runs/solve"


def _solvers() -> dict:
    """Registered envs with an exact solution: name -> (entry, its solver module)."""
    return {name: (entry, entry.load_solver()) for name, entry in registry.ENVS.items() if entry.solver is not None}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    solvers = _solvers()
    parser.add_argument(
        "world",
        help=f"a grid-world spec (.toml), a shipped world ({', '.join(gridworld.shipped_names())}), or an env: {', '.join(solvers)}",
    )
    parser.add_argument("--method", choices=sorted(METHODS), default="vi", help="vi: value iteration (default); pi: policy iteration")
    parser.add_argument("--tol", type=float, default=1e-10, help="value iteration: proved bound on max|V - V*| (default 1e-10)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON instead of tables")
    parser.add_argument("--plot", metavar="FILE.png", default=None,
                        help=f"write a value heat map with policy arrows (an env's default: {PLOT_FOLDER}/ENV_LAYOUT_values.png)")
    for name, (_, solver) in solvers.items():
        group = parser.add_argument_group(f"{name} only")
        for option in solver.OPTIONS:
            options.add_flag(group, option, option.default)


def run(args: argparse.Namespace) -> int:
    solvers = _solvers()
    if args.world in solvers:
        return _run_env(solvers[args.world][1], args)
    for name, (_, solver) in solvers.items():
        for option in solver.OPTIONS:
            if getattr(args, option.dest, None) is not None:
                raise ValueError(f"{option.flag}: only for 'marl solve {name}'; a grid world sets it in its spec")
    world = gridworld.load(args.world)
    result = world.solve(args.method, tol=args.tol)
    values = world.grid([float(v) for v in result.V])
    policy = world.policy_grid(result.policy)
    if args.plot:
        terminals = {cell for cell in world.cells if world.is_terminal(cell)}
        grid = np.array([[np.nan if v is None else v for v in row] for row in values])
        title = f"{world.name}: V* and the optimal policy ({METHODS[args.method]}, gamma {world.gamma:g}, slip {world.slip:g})"
        save_value_map(args.plot, [Panel(title, world.plan, grid, policy, terminals)], bar_label="V*: expected return from the cell")
    if args.json:
        print(json.dumps({
            "world": world.name,
            "values": values,
            "policy": policy,
            "iterations": result.iterations,
            "method": args.method,
            "error_bound": result.error_bound,
            "gamma": world.gamma,
            "slip": world.slip,
            "q": _grid_q(world, result.Q),
        }))
        return 0
    arrows = _arrows()
    print(f"{world.name}: {world.description or 'grid world'}")
    print(f"solved by {METHODS[args.method]} in {result.iterations} {'sweeps' if args.method == 'vi' else 'policy evaluations'}; "
          f"max|V - V*| <= {result.error_bound:.1e}")
    print("\nvalues:")
    for r, row in enumerate(values):
        print(" ".join(f"{'#####':>8}" if v is None else f"{v:8.3f}" for v in row))
    print("\npolicy:")
    for r, row in enumerate(policy):
        marks = []
        for c, action in enumerate(row):
            ch = world.plan.rows[r][c]
            marks.append(ch if action is None else arrows[action])
        print(" ".join(marks))
    if args.plot:
        print(f"\nvalue map written to {args.plot}")
    return 0


def _arrows() -> dict[str, str]:
    encoding = getattr(sys.stdout, "encoding", None) or "ascii"
    try:
        "".join(gridworld.ARROWS.values()).encode(encoding)
        return gridworld.ARROWS
    except (UnicodeEncodeError, LookupError):
        return gridworld.ASCII_ARROWS


def _run_env(solver, args: argparse.Namespace) -> int:
    """The exact solution of a registered env: its options as parameters, its errors in the flags' words."""
    parameters = options.given(solver.OPTIONS, args)
    try:
        solution = solver.solve(method=args.method, tol=args.tol, plot=args.plot, plot_folder=PLOT_FOLDER, progress=not args.json, **parameters)
    except ValueError as error:
        raise ValueError(options.flag_named(str(error), solver.OPTIONS)) from None
    print(json.dumps(solution.json) if args.json else "\n".join(solution.text))
    return 0


def _q_cell(names, row) -> dict:
    return {name: (float(q) if np.isfinite(q) else None) for name, q in zip(names, row)}


def _grid_q(world, Q: np.ndarray) -> list[list]:
    """Q per cell as {action: value} (null on walls and terminals, which have no actions)."""
    names = list(gridworld.ACTION_NAMES)
    return world.grid([None if world.is_terminal(cell) else _q_cell(names, Q[s]) for s, cell in enumerate(world.cells)])
