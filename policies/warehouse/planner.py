"""The exact planner: act in ``warehouse_v0`` by the optimal policy of the extracted MDP.

:class:`ValueIterationPolicy` extracts the single-robot MDP of the env's config
(:func:`envs.warehouse.mdp.extract`: same plan, slip and rewards), solves it by value
iteration (or policy iteration) and then looks actions up in the optimal table.

State access: the table is indexed by (cell, loaded), which the policy reads from the
env it was built with (``env.robot_cells`` and ``env.loaded``), not from the
observation vectors: those carry the same information, but reading the env's state
keeps the planner exact and independent of the observation layout. So ``act`` must be
called with observations of that same env, after its latest ``reset`` / ``step``.

With several robots each one follows the single-robot optimum and ignores the others
(no congestion model): exact for one robot, a baseline for fleets.

:class:`NearestStationPolicy` is the obvious heuristic to compare with: always move
towards the nearest station of the kind you need, by path length, ignoring slips.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from marl import motion
from envs.warehouse.mdp import DEFAULT_GAMMA, WarehouseMDP, extract
from envs.warehouse.layouts import DROP, PICKUP
from marl.mdp import SolveResult, policy_iteration, value_iteration
from marl.files import write_atomic
from policies.base import Policy, check_policy_file

FORMAT = "marl-arena value-iteration policy v1"


class ValueIterationPolicy(Policy):
    """The optimal single-robot policy of a warehouse env, solved exactly.

    env: a ``warehouse_v0`` parallel env with discrete actions (its state is read in ``act``).
    gamma: discount of the extracted MDP, in [0, 1). tol: value-iteration accuracy
    (a proved bound on max|V - V*|). method: ``"vi"`` or ``"pi"``.
    """

    algo = "value_iteration"

    def __init__(self, env, gamma: float = DEFAULT_GAMMA, tol: float = 1e-8, method: str = "vi", _solution=None, _wmdp=None):
        if method not in ("vi", "pi"):
            raise ValueError(f"method: must be 'vi' (value iteration) or 'pi' (policy iteration), got {method!r}")
        self.env = env
        self.gamma = float(gamma)
        self.method = method
        self.wmdp: WarehouseMDP = _wmdp if _wmdp is not None else extract(env.config, gamma=gamma)
        if _solution is None:
            _solution = value_iteration(self.wmdp.mdp, tol=tol) if method == "vi" else policy_iteration(self.wmdp.mdp)
        self.solution: SolveResult = _solution
        self._agent_index = {agent: i for i, agent in enumerate(env.possible_agents)}

    @staticmethod
    def applies_to(env) -> bool:
        """True for a ``warehouse_v0`` env with grid (discrete) actions, the MDP's."""
        return env.metadata.get("name", "").startswith("warehouse") and not env.config.continuous

    @property
    def table(self) -> np.ndarray:
        """The optimal action of every state (index ``2 * cell_index + loaded``)."""
        return self.solution.policy

    def value(self, cell, loaded: bool = False) -> float:
        """V*(cell, loaded): the optimal expected discounted return from that state."""
        return float(self.solution.V[self.wmdp.state(cell, loaded)])

    @property
    def start_value(self) -> float:
        """V* of an empty robot on the plan's first spawn cell."""
        return float(self.solution.V[self.wmdp.start_state])

    def act(self, observations, deterministic: bool = True) -> dict[str, int]:
        cells, loaded = self.env.robot_cells, self.env.loaded
        actions = {}
        for agent in observations:
            i = self._agent_index.get(agent)
            if i is None:
                raise ValueError(f"observations: unknown agent {agent!r}; agents are {list(self._agent_index)}")
            actions[agent] = int(self.table[self.wmdp.state(cells[i], loaded[i])])
        return actions

    # --- save / load ---------------------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> Path:
        """Write the solved table (JSON: what it was solved for, the policy, the values)."""
        s = self.solution
        data = {
            "format": FORMAT,
            "algo": self.algo,
            "gamma": self.gamma,
            "method": self.method,
            "env": _fingerprint(self.wmdp),
            "policy": s.policy.tolist(),
            "values": s.V.tolist(),
            "iterations": s.iterations,
            "residual": s.residual,
            "error_bound": s.error_bound,
        }
        return write_atomic(path, lambda tmp: Path(tmp).write_text(json.dumps(data)))

    @classmethod
    def load(cls, path: str | os.PathLike, env=None, **kwargs) -> "ValueIterationPolicy":
        """Read a saved table for ``env``; a ValueError if the file is not one or was solved for another env."""
        if env is None:
            raise ValueError("env: ValueIterationPolicy.load needs the warehouse env it will act in")
        path = check_policy_file(path, "policy")
        try:
            data = json.loads(path.read_text())
            if data.get("format") != FORMAT:
                raise KeyError("format")
            gamma, method = float(data["gamma"]), str(data["method"])
            policy = np.asarray(data["policy"], dtype=np.int64)
            values = np.asarray(data["values"], dtype=np.float64)
            saved_env = data["env"]
        except (ValueError, KeyError, TypeError) as error:
            raise ValueError(f"policy: {str(path)!r} is not a saved ValueIterationPolicy ({error})") from None
        wmdp = extract(env.config, gamma=gamma)
        fingerprint = _fingerprint(wmdp)
        if saved_env != fingerprint:
            diff = sorted(k for k in saved_env if saved_env.get(k) != fingerprint.get(k))
            raise ValueError(f"policy: {str(path)!r} was solved for another warehouse (differs in {diff})")
        mdp = wmdp.mdp
        if policy.shape != (mdp.n_states,) or values.shape != (mdp.n_states,):
            raise ValueError(f"policy: {str(path)!r} has tables of the wrong size for this layout")
        solution = SolveResult(
            V=values,
            policy=mdp.check_policy(policy),
            Q=mdp.R + gamma * (mdp.P @ values).reshape(mdp.shape),
            iterations=int(data.get("iterations", 0)),
            residual=float(data.get("residual", np.nan)),
            error_bound=float(data.get("error_bound", np.nan)),
            method=method,
        )
        return cls(env, gamma=gamma, method=method, _solution=solution, _wmdp=wmdp)


def _fingerprint(wmdp: WarehouseMDP) -> dict:
    """What a saved table was solved for: the plan, the slip and the reward fields."""
    cfg = wmdp.config
    return {
        "layout": list(wmdp.plan.rows),
        "slip": cfg.slip,
        "delivery_reward": cfg.delivery_reward,
        "living_penalty": cfg.living_penalty,
        "collision_penalty": cfg.collision_penalty,
        "shaping": cfg.shaping,
        "shaping_gamma": cfg.shaping_gamma,
    }


class NearestStationPolicy(Policy):
    """Heuristic: move to the neighbour closest (by path) to the nearest needed station.

    Empty robots head for Cutting, loaded ones for Makeup; blocked moves are never chosen,
    so a robot standing on its target station steps off and back on (entering is what
    counts). Ties go to the lowest action index. Reads the env's state like the planner.
    """

    algo = "nearest_station"

    def __init__(self, env):
        self.env = env
        plan = env.plan
        self._distance = (plan.distance_map(plan.cells(PICKUP)), plan.distance_map(plan.cells(DROP)))
        self._agent_index = {agent: i for i, agent in enumerate(env.possible_agents)}

    def _best_move(self, cell, loaded: bool) -> int:
        dist = self._distance[int(loaded)]
        best, best_d = int(motion.Action.STAY), np.inf
        for action in list(motion.Action)[1:]:
            nxt = motion.successor(self.env.plan, cell, action)
            if nxt != cell and dist[nxt] < best_d:
                best, best_d = int(action), dist[nxt]
        return best

    def act(self, observations, deterministic: bool = True) -> dict[str, int]:
        cells, loaded = self.env.robot_cells, self.env.loaded
        return {agent: self._best_move(cells[self._agent_index[agent]], loaded[self._agent_index[agent]]) for agent in observations}

    def save(self, path: str | os.PathLike) -> Path:
        return write_atomic(path, lambda tmp: Path(tmp).write_text(json.dumps({"algo": self.algo})))

    @classmethod
    def load(cls, path: str | os.PathLike, env=None, **kwargs) -> "NearestStationPolicy":
        if env is None:
            raise ValueError("env: NearestStationPolicy.load needs the env it will act in")
        check_policy_file(path, "policy")
        return cls(env)
