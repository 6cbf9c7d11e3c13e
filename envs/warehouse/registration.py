"""The warehouse's entry in the env registry (:mod:`envs.registry`): what ``marl`` offers for it."""

from __future__ import annotations

from envs.registry import EnvEntry
from marl.options import LAYOUT, MAX_CYCLES, Option, integer

ENTRIES = (
    EnvEntry(
        name="warehouse",
        module="envs.warehouse_v0",
        config="envs.warehouse.config:WarehouseConfig",
        report="envs.warehouse.report",
        options=(
            LAYOUT,
            Option("--robots", "n_robots", "fleet size"),
            MAX_CYCLES,
            Option("--slip", "slip", "probability of veering to each side"),
            Option("--agent-id", "agent_id", "observations end with a one-hot robot id (for a shared policy)"),
            Option("--task", "task", "continuing (parts never run out) or batch (--parts parts; the episode ends when all are delivered)"),
            Option("--parts", "n_parts", "parts in the batch (--task batch only)", parse=integer("n_parts")),
            Option("--shaping", "shaping", "potential-based shaping while training, 0 = off", train_only=True, default=0.02),
        ),
        solver="envs.warehouse.solve",
    ),
)
