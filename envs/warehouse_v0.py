"""Versioned entry point of the warehouse env (PettingZoo style): ``from envs import warehouse_v0``."""

from envs.warehouse.warehouse import WarehouseEnv, env, parallel_env, vector_env

__all__ = ["WarehouseEnv", "env", "parallel_env", "vector_env"]
