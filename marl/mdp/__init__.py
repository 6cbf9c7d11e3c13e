"""Finite MDPs with sparse transitions, and exact solvers whose guarantees hold in floating point.

The package, one job per module:

* :mod:`~marl.mdp.model`: the :class:`MDP` (sparse transitions, rewards, terminal states,
  action masks), pymdptoolbox's array layouts in and out, ``.npz`` files.
* :mod:`~marl.mdp.backup`: the Bellman backup, the :class:`SolveResult` every solver
  returns, and MacQueen's bounds with exact row sums and round-off.
* :mod:`~marl.mdp.discounted`: value iteration (Jacobi, Gauss-Seidel), policy iteration,
  modified policy iteration, linear programming.
* :mod:`~marl.mdp.structure`: gamma = 1: end components, refusal of ill-posed problems,
  interval iteration.
* :mod:`~marl.mdp.finite_horizon`: backward induction over a fixed number of stages.
* :mod:`~marl.mdp.average`: relative value iteration for the long-run reward per step.
* :mod:`~marl.mdp.evaluate`: values of deterministic and stochastic policies, near-optimal actions.
* :mod:`~marl.mdp.examples`: random MDPs, the gambler's problem, pymdptoolbox's forest, mazes.

``docs/mdp.md`` says what each solver guarantees and which to use when.
"""

from marl.mdp.average import relative_value_iteration
from marl.mdp.backup import (
    SolveResult,
    certify,
    greedy_policy,
    q_values,
    tol_floor,
)
from marl.mdp.discounted import (
    linear_programming,
    modified_policy_iteration,
    policy_iteration,
    value_iteration,
)
from marl.mdp.evaluate import (
    DIRECT_SOLVE_MAX_STATES,
    evaluate_policy,
    near_optimal_actions,
    policy_q_values,
    policy_table,
)
from marl.mdp.examples import chain, forest, gambler, grid_maze, random_mdp
from marl.mdp.finite_horizon import finite_horizon
from marl.mdp.model import MDP, ROUNDOFF, ROW_SUM_TOL, load, reaching
from marl.mdp.structure import EndComponents, bellman_error_bound, end_components, maximal_end_components, proper_policy

__all__ = [
    "DIRECT_SOLVE_MAX_STATES",
    "MDP",
    "ROUNDOFF",
    "ROW_SUM_TOL",
    "EndComponents",
    "SolveResult",
    "bellman_error_bound",
    "certify",
    "chain",
    "end_components",
    "evaluate_policy",
    "finite_horizon",
    "forest",
    "gambler",
    "greedy_policy",
    "grid_maze",
    "linear_programming",
    "load",
    "maximal_end_components",
    "modified_policy_iteration",
    "near_optimal_actions",
    "policy_iteration",
    "policy_q_values",
    "policy_table",
    "proper_policy",
    "q_values",
    "random_mdp",
    "reaching",
    "relative_value_iteration",
    "tol_floor",
    "value_iteration",
]
