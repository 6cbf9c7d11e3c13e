"""The garment-factory fleet env; see :mod:`envs.warehouse.warehouse`."""

from envs.warehouse.config import WarehouseConfig
from envs.warehouse.warehouse import WarehouseEnv, env, parallel_env

__all__ = ["WarehouseConfig", "WarehouseEnv", "env", "parallel_env"]
