"""What plays ``warehouse_v0`` besides the generic learners (see :mod:`policies.players`)."""

from __future__ import annotations

from policies.players import EnvPlayers
from policies.warehouse.encoder import WarehouseStateEncoder
from policies.warehouse.fleet_planner import FleetPlanner
from policies.warehouse.planner import ValueIterationPolicy

PLAYERS = EnvPlayers(
    envs=("warehouse_v0",),
    encoder=WarehouseStateEncoder,
    baselines={
        # Each robot follows the exact single-robot optimum and ignores the others: the cost of congestion.
        "value iteration (each robot alone)": ValueIterationPolicy,
        # Prioritized cooperative A* with a space-time reservation table: what real fleets run.
        "fleet planner (cooperative A*)": FleetPlanner,
    },
    moved_modules={f"policies.{name}": f"policies.warehouse.{name}" for name in ("planner", "fleet_planner", "cooperative_astar")},
)
