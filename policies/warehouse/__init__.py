"""Players of warehouse_v0 that only that env serves: the exact planner, the fleet planner, its tabular encoder."""
