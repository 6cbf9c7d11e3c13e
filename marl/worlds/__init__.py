"""Example grid worlds from the course, as TOML specs (read by :mod:`marl.gridworld`)."""
