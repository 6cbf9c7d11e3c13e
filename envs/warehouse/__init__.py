"""The garment-factory fleet env: its config, layouts, drawing, MDP, report and registry entry; the env itself is :mod:`envs.warehouse.warehouse` (import it from ``envs.warehouse_v0``)."""
