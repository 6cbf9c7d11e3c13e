"""PettingZoo environments of marl-arena; import the versioned modules, e.g. ``envs.warehouse_v0``."""
