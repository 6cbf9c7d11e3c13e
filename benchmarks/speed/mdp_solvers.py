"""Benchmark: every exact MDP solver on random and on structured MDPs (not a timed test).

Cases (``--cases``):

* ``random``: :func:`marl.mdp.random_mdp`, |A| = 5, at most 3 successors per (state,
  action), Dirichlet(1) rows, rewards in [0, 1]; gamma 0.95 and 0.99. They mix in a few
  sweeps, which flatters value iteration.
* ``maze``: :func:`marl.mdp.grid_maze`, perfect mazes of 10^4, 10^5, 10^6 free cells,
  slip 0.1, goal +1, 10 pits -1, living reward -0.01; gamma 0.99 and 0.999.
* ``chain``: :func:`marl.mdp.chain`, a 10^4-cell corridor (forward 0.9 / back 0.1) to a
  goal; gamma 0.99 and 0.999: the slowest mixing of all.

Solvers, all at ``tol`` = 1e-6 where they take one:

* ``VI jacobi`` / ``VI gauss-seidel``: ``value_iteration(method=...)``, proved stop.
* ``PI``: ``policy_iteration`` (exact evaluations; sparse LU on mazes and chains).
* ``MPI m=20``: ``modified_policy_iteration``.
* ``LP (HiGHS)``: ``linear_programming`` with a time limit.
* ``plain VI``: the textbook stop ``max|V_k+1 - V_k| < tol (1 - gamma) / (2 gamma)``.
* ``pymdptoolbox VI``: ``mdptoolbox.mdp.ValueIteration(epsilon=tol)`` when installed
  (``pip install -e .[mdptoolbox]``), end to end including its input checks.

A solver is not run where it would take too long (see ``LIMITS``); the table says so
rather than leaving the row out. Each row: sweeps (or policy evaluations / simplex
iterations), CPU seconds (``time.process_time``), the proved bound, and the *true*
error max|V - V*| against the reference: policy iteration where it runs, else value
iteration to a proved 1e-10 (the row says which). Prints a Markdown table and writes
``benchmarks/results/mdp_solvers.json``.

    python benchmarks/speed/mdp_solvers.py                     # everything (about half an hour on 2 cores)
    python benchmarks/speed/mdp_solvers.py --cases maze --sizes 10000
    python benchmarks/speed/mdp_solvers.py --cases chain --update   # re-measure the chains, keep the other rows
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import scipy
from tqdm import tqdm

from marl.files import write_json
from marl.mdp import (
    MDP,
    chain,
    grid_maze,
    linear_programming,
    modified_policy_iteration,
    policy_iteration,
    q_values,
    random_mdp,
    value_iteration,
)

RESULTS = Path(__file__).resolve().parents[1] / "results" / "mdp_solvers.json"  # benchmarks/results/

#: The most states each solver is run on, per case kind (a longer run is predictable and too slow).
LIMITS = {
    "PI": {"random": 10**6, "maze": 10**5, "chain": 10**6},
    "LP (HiGHS)": {"random": 10**3, "maze": 10**5, "chain": 10**5},
    "plain VI": {"random": 10**6, "maze": 10**5, "chain": 10**5},
    "pymdptoolbox VI": {"random": 10**4, "maze": 10**4, "chain": 10**4},
}
LP_TIME_LIMIT = 120.0


def plain_value_iteration(mdp: MDP, tol: float, max_iter: int = 1_000_000) -> tuple[np.ndarray, int]:
    """The textbook sweep: V <- max_a (R + gamma P V) until the change is below tol (1-gamma) / (2 gamma)."""
    threshold = tol * (1.0 - mdp.gamma) / (2.0 * mdp.gamma)
    V = np.zeros(mdp.n_states)
    for sweep in range(1, max_iter + 1):
        new = q_values(mdp, V).max(axis=1)
        change = float(np.max(np.abs(new - V)))
        V = new
        if change < threshold:
            break
    return V, sweep


def mdptoolbox_value_iteration(mdp: MDP, tol: float):
    """pymdptoolbox's ValueIteration, end to end (its input format, its checks, its run)."""
    import mdptoolbox.mdp
    import scipy.sparse as sp

    mats, R = mdp.to_arrays()
    if mdp.terminal.any():  # pymdptoolbox needs stochastic rows: a terminal becomes a self-loop paying
        t = np.flatnonzero(mdp.terminal)  # R (1 - gamma) per step, which is worth R, as here
        loop = sp.csr_array((np.ones(t.size), (t, t)), shape=mats[0].shape)
        mats = [m + loop for m in mats]
        R = R.copy()
        R[t] *= 1.0 - mdp.gamma
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        solver = mdptoolbox.mdp.ValueIteration([sp.csr_matrix(m) for m in mats], R, mdp.gamma, epsilon=tol, max_iter=1_000_000)
        solver.run()
    return np.asarray(solver.V, dtype=np.float64), int(solver.iter)


def mdptoolbox_available() -> bool:
    try:
        import mdptoolbox.mdp  # noqa: F401
    except ImportError:
        return False
    return True


def cpu_timed(fn, *args, **kwargs):
    start = time.process_time()
    out = fn(*args, **kwargs)
    return out, time.process_time() - start


def build(kind: str, n: int, gamma: float, seed: int) -> MDP:
    if kind == "random":
        return random_mdp(n, 5, 3, gamma=gamma, seed=seed)
    if kind == "maze":
        return grid_maze(n, gamma=gamma, seed=seed)
    return chain(n, gamma=gamma)


def run_case(kind: str, n: int, gamma: float, tol: float, seed: int, with_toolbox: bool) -> dict:
    mdp, build_s = cpu_timed(build, kind, n, gamma, seed)
    S = mdp.n_states
    rows: list[dict] = []
    results: dict[str, np.ndarray] = {}

    def add(method, V, seconds, sweeps, bound=None, converged=True, note=""):
        rows.append({"method": method, "cpu_seconds": seconds, "sweeps": sweeps, "proved_bound": bound,
                     "converged": converged, "note": note})
        results[method] = V

    def skip(method, why):
        rows.append({"method": method, "cpu_seconds": None, "sweeps": None, "proved_bound": None, "converged": None,
                     "note": why, "true_error": None})

    for method, name in (("jacobi", "VI jacobi"), ("gauss-seidel", "VI gauss-seidel")):
        r, s = cpu_timed(value_iteration, mdp, tol=tol, method=method)
        add(name, r.V, s, r.iterations, r.error_bound, r.converged)
    r, s = cpu_timed(modified_policy_iteration, mdp, tol=tol, m=20)
    add("MPI m=20", r.V, s, r.iterations, r.error_bound, r.converged)
    reference, reference_name = None, None
    if S <= LIMITS["PI"][kind]:
        r, s = cpu_timed(policy_iteration, mdp, method="auto" if kind == "random" else "direct")
        add("PI", r.V, s, r.iterations, r.error_bound, r.converged, "policy evaluations")
        reference, reference_name = r.V, "PI"
    else:
        skip("PI", f"not run above {LIMITS['PI'][kind]:.0e} states ({kind}: a policy change moves one cell per iteration)")
    if S <= LIMITS["LP (HiGHS)"][kind]:
        try:
            r, s = cpu_timed(linear_programming, mdp, time_limit=LP_TIME_LIMIT)
            add("LP (HiGHS)", r.V, s, r.iterations, r.error_bound, r.converged, "simplex iterations")
            if reference is None:
                reference, reference_name = r.V, "LP"
        except RuntimeError:
            skip("LP (HiGHS)", f"HiGHS hit its {LP_TIME_LIMIT:.0f} s time limit")
    else:
        skip("LP (HiGHS)", f"not run above {LIMITS['LP (HiGHS)'][kind]:.0e} states")
    if S <= LIMITS["plain VI"][kind]:
        (V, sweeps), s = cpu_timed(plain_value_iteration, mdp, tol)
        add("plain VI", V, s, sweeps, None, True, "textbook stop; no proved bound")
    else:
        skip("plain VI", f"not run above {LIMITS['plain VI'][kind]:.0e} states (about 1/(1 - gamma) x more sweeps)")
    if with_toolbox:
        if S <= LIMITS["pymdptoolbox VI"][kind]:
            (V, sweeps), s = cpu_timed(mdptoolbox_value_iteration, mdp, tol)
            add("pymdptoolbox VI", V, s, sweeps, None, True, "end to end, incl. its input checks")
        else:
            skip("pymdptoolbox VI", f"not run above {LIMITS['pymdptoolbox VI'][kind]:.0e} states (its input checks)")
    if reference is None:
        r, s = cpu_timed(value_iteration, mdp, tol=1e-10)
        reference, reference_name = r.V, f"VI to a proved {r.error_bound:.0e} ({s:.0f} CPU s)"
    for row in rows:
        if row["method"] in results:
            row["true_error"] = float(np.max(np.abs(results[row["method"]] - reference)))
    return {"kind": kind, "n_states": S, "n_actions": mdp.n_actions, "nnz": int(mdp.P.nnz), "gamma": gamma, "tol": tol,
            "seed": seed, "build_cpu_seconds": build_s, "reference": reference_name, "results": rows}


def case_key(case: dict) -> tuple:
    """What identifies a case across runs: its kind, its number of states and its discount."""
    return case["kind"], case["n_states"], case["gamma"]


def case_order(case: dict) -> tuple:
    """The table's order: mazes, chains, random MDPs; smaller first; then the discount."""
    return ["maze", "chain", "random"].index(case["kind"]), case["n_states"], case["gamma"]


def fmt(x, spec):
    return "n/a" if x is None else format(x, spec)


def markdown_table(cases: list[dict]) -> str:
    lines = ["| case | \\|S\\| | gamma | solver | sweeps | CPU s | proved bound | true error | note |",
             "|---|---:|---:|---|---:|---:|---:|---:|---|"]
    for case in cases:
        for row in case["results"]:
            sweeps = "-" if row["sweeps"] is None else f"{row['sweeps']:,}"
            bound = fmt(row["proved_bound"], ".1e")
            error = fmt(row.get("true_error"), ".1e")
            if row.get("true_error") is not None and row["true_error"] > case["tol"]:
                error = f"**{error}**"
            note = row["note"] + ("" if row["converged"] in (True, None) else " (not converged)")
            lines.append(f"| {case['kind']} | {case['n_states']:,} | {case['gamma']} | {row['method']} | {sweeps} | "
                         f"{fmt(row['cpu_seconds'], '.2f')} | {bound} | {error} | {note} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", choices=["random", "maze", "chain"], default=["maze", "chain", "random"])
    parser.add_argument("--sizes", type=int, nargs="+", default=None, help="override the sizes of every case kind")
    parser.add_argument("--tol", type=float, default=1e-6)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-toolbox", action="store_true", help="skip pymdptoolbox even if installed")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--update", action="store_true",
                        help="keep the cases of --out that this run does not measure (same kind, |S| and gamma are "
                             "replaced) and add this run to its list of runs")
    args = parser.parse_args(argv)
    kept, runs = [], []
    if args.update and args.out.exists():
        previous = json.loads(args.out.read_text())
        kept, runs = previous["cases"], previous.get("runs", [])
    with_toolbox = not args.no_toolbox and mdptoolbox_available()
    if not with_toolbox:
        print("pymdptoolbox: not installed (pip install -e .[mdptoolbox]) or skipped", file=sys.stderr)
    plan = {"random": ([1_000, 10_000, 100_000], [0.95, 0.99]),
            "maze": ([10_000, 100_000, 1_000_000], [0.99, 0.999]),
            "chain": ([10_000], [0.99, 0.999])}
    grid = [(kind, n, g) for kind in args.cases for n in (args.sizes or plan[kind][0]) for g in plan[kind][1]]
    cases, started = [], time.strftime("%Y-%m-%d %H:%M:%S")
    for kind, n, g in tqdm(grid, desc="MDP solver cases", unit="case"):
        cases.append(run_case(kind, n, g, args.tol, args.seed, with_toolbox))
        measured = {case_key(c) for c in cases}
        everything = sorted([c for c in kept if case_key(c) not in measured] + cases, key=case_order)
        table = markdown_table(everything)
        this_run = {"date": started, "complete": len(cases) == len(grid), "kinds": args.cases, "sizes": args.sizes,
                    "load_average": os.getloadavg()}
        report = {  # written after every case, so an interrupted run keeps what it measured
            "benchmark": "mdp_solvers",
            "date": time.strftime("%Y-%m-%d %H:%M:%S"),
            "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(), "python": platform.python_version(),
                        "numpy": np.__version__, "scipy": scipy.__version__, "load_average": os.getloadavg()},
            "pymdptoolbox": with_toolbox,
            "complete": len(cases) == len(grid),
            "cases": everything,
            "table": table,
            "runs": [r for r in runs if r["date"] != started] + [this_run],
        }
        write_json(args.out, report)
    print(table)
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
