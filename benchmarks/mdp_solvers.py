"""Benchmark: exact MDP solvers on random sparse MDPs (not a timed test).

Random MDPs from :func:`marl.mdp.random_mdp`: |A| = 5, at most 3 successors per
(state, action) with Dirichlet(1) probabilities, rewards uniform in [0, 1]; |S| = 10^3,
10^4, 10^5, 10^6; gamma 0.95 and 0.99; tolerance 1e-6. In the same run, per case:

* ``ours: value_iteration`` — marl.mdp.value_iteration(tol): MacQueen's bounds, returns
  the midpoint of the proved box around V*.
* ``ours: policy_iteration`` — marl.mdp.policy_iteration (exact evaluations).
* ``plain sparse VI`` — the textbook baseline: the same sparse sweep, stopped when
  ``max|V_k+1 - V_k| < tol (1 - gamma) / (2 gamma)`` (which guarantees tol / 2).
* ``pymdptoolbox`` — ``mdptoolbox.mdp.ValueIteration(epsilon=tol)`` when the optional
  extra is installed (``pip install -e .[mdptoolbox]``), end to end including its input
  checks; only up to |S| = 10^4 (its checks grow too slow beyond that).

Each gets its wall-clock seconds, sweeps (or policy evaluations), and its *true* error
``max|V - V*|`` against V* from a tight solve (value iteration to a proved 1e-11,
cross-checked against policy iteration). Prints a table and writes
``benchmarks/results/mdp_solvers.json``.

    python benchmarks/mdp_solvers.py                 # the full grid (minutes; 10^6 dominates)
    python benchmarks/mdp_solvers.py --sizes 1000 10000 --gammas 0.95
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

from marl.mdp import MDP, policy_iteration, q_values, random_mdp, value_iteration

RESULTS = Path(__file__).parent / "results" / "mdp_solvers.json"
MDPTOOLBOX_MAX_STATES = 10_000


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

    S, A = mdp.shape
    P = [sp.csr_matrix(mdp.P[np.arange(S) * A + a]) for a in range(A)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        solver = mdptoolbox.mdp.ValueIteration(P, mdp.R, mdp.gamma, epsilon=tol, max_iter=1_000_000)
        solver.run()
    return np.asarray(solver.V, dtype=np.float64), int(solver.iter)


def mdptoolbox_available() -> bool:
    try:
        import mdptoolbox.mdp  # noqa: F401
    except ImportError:
        return False
    return True


def timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


def run_case(n_states: int, gamma: float, tol: float, seed: int, with_toolbox: bool) -> dict:
    mdp, build_s = timed(random_mdp, n_states, 5, 3, gamma=gamma, seed=seed)
    reference, ref_s = timed(value_iteration, mdp, tol=1e-11)
    v_star = reference.V
    rows = []

    def add(method: str, V: np.ndarray, seconds: float, sweeps: int, bound=None, note: str = ""):
        rows.append({
            "method": method,
            "seconds": seconds,
            "end_to_end_seconds": seconds + (build_s if method.startswith(("ours", "plain")) else 0.0),
            "sweeps": sweeps,
            "true_error": float(np.max(np.abs(V - v_star))),
            "proved_bound": bound,
            "note": note,
        })

    vi, s = timed(value_iteration, mdp, tol=tol)
    add("ours: value_iteration", vi.V, s, vi.iterations, vi.error_bound)
    pi, s = timed(policy_iteration, mdp)
    add("ours: policy_iteration", pi.V, s, pi.iterations, pi.error_bound, "policy evaluations")
    (V, sweeps), s = timed(plain_value_iteration, mdp, tol)
    add("plain sparse VI", V, s, sweeps, tol / 2)
    if with_toolbox and n_states <= MDPTOOLBOX_MAX_STATES:
        (V, sweeps), s = timed(mdptoolbox_value_iteration, mdp, tol)
        add("pymdptoolbox", V, s, sweeps, None, "end to end, incl. its input checks")
    return {
        "n_states": n_states,
        "n_actions": 5,
        "max_successors": 3,
        "nnz": int(mdp.P.nnz),
        "gamma": gamma,
        "tol": tol,
        "seed": seed,
        "build_seconds": build_s,
        "reference": {"method": "value_iteration(tol=1e-11)", "seconds": ref_s, "sweeps": reference.iterations,
                      "bound": reference.error_bound, "max_diff_to_policy_iteration": float(np.max(np.abs(v_star - pi.V)))},
        "results": rows,
    }


def print_table(cases: list[dict]) -> None:
    header = f"{'|S|':>9} {'gamma':>5}  {'method':<24} {'seconds':>9} {'end-to-end':>10} {'sweeps':>7} {'true error':>11} {'<= tol?':>7}"
    print(header)
    print("-" * len(header))
    for case in cases:
        for row in case["results"]:
            ok = "yes" if row["true_error"] <= case["tol"] else "NO"
            print(f"{case['n_states']:>9,} {case['gamma']:>5}  {row['method']:<24} {row['seconds']:>9.3f} "
                  f"{row['end_to_end_seconds']:>10.3f} {row['sweeps']:>7} {row['true_error']:>11.2e} {ok:>7}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1_000, 10_000, 100_000, 1_000_000])
    parser.add_argument("--gammas", type=float, nargs="+", default=[0.95, 0.99])
    parser.add_argument("--tol", type=float, default=1e-6)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-toolbox", action="store_true", help="skip pymdptoolbox even if installed")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    with_toolbox = not args.no_toolbox and mdptoolbox_available()
    if not with_toolbox:
        print("pymdptoolbox: not installed (pip install -e .[mdptoolbox]) or skipped", file=sys.stderr)
    cases = []
    grid = [(n, g) for n in args.sizes for g in args.gammas]
    for n, g in tqdm(grid, desc="MDP solver cases", unit="case"):
        cases.append(run_case(n, g, args.tol, args.seed, with_toolbox))
    print_table(cases)
    report = {
        "benchmark": "mdp_solvers",
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(), "python": platform.python_version(),
                    "numpy": np.__version__, "scipy": scipy.__version__},
        "pymdptoolbox": with_toolbox,
        "cases": cases,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    from marl.files import write_atomic

    write_atomic(args.out, lambda tmp: Path(tmp).write_text(json.dumps(report, indent=2)))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
