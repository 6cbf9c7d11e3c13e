"""The tabular state of a ``warehouse_v0`` robot, read from its observation (see :mod:`policies.encoders`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class WarehouseStateEncoder:
    """State = (cell, load[, occupancy of the 4 neighbouring cells]) of a ``warehouse_v0`` robot.

    height, width: the plan's size, to turn the normalised position back into a cell.
    occupancy_bits: add 4 bits, one per neighbouring cell (E, N, W, S), set when the
        robot range-finder ray that way meets another robot within one cell; needs
        ``n_rays`` to be a multiple of 4 so rays point exactly E, N, W, S.
    n_rays, ray_range: the env's range-finder settings.
    position, loaded, robot_rays: where the fields of those names start in the observation
        (from the env's layout; the defaults are ``warehouse_v0``'s, for encoders saved
        before the positions were recorded).

    Index = ((row * width + col) * 2 + load) * (16 if occupancy_bits else 1) + bits.
    """

    height: int
    width: int
    occupancy_bits: bool = False
    n_rays: int = 8
    ray_range: float = 5.0
    position: int = 0
    loaded: int = 4
    robot_rays: int | None = None

    kind = "warehouse"

    def __post_init__(self) -> None:
        if self.occupancy_bits and (self.n_rays == 0 or self.n_rays % 4):
            raise ValueError(
                f"occupancy_bits: needs the env's n_rays to be a positive multiple of 4 (rays due "
                f"E, N, W, S), got n_rays={self.n_rays}"
            )

    @classmethod
    def for_env(cls, env, occupancy_bits: bool = False) -> "WarehouseStateEncoder":
        cfg, layout = env.config, env.observation_layout
        return cls(
            env.plan.height, env.plan.width, occupancy_bits, cfg.n_rays, cfg.ray_range,
            position=layout.start("position"), loaded=layout.start("loaded"), robot_rays=layout.start("rays_robots"),
        )  # fmt: skip

    @property
    def n_states(self) -> int:
        return self.height * self.width * 2 * (16 if self.occupancy_bits else 1)

    def cell_load(self, state: int) -> tuple[tuple[int, int], bool]:
        """The (row, col) and load flag a state index stands for (occupancy bits dropped)."""
        base = state // (16 if self.occupancy_bits else 1)
        cell, load = divmod(base, 2)
        return divmod(cell, self.width), bool(load)

    def encode(self, observations: np.ndarray) -> np.ndarray:
        """(N, obs_size) observations -> (N,) state indices."""
        obs = np.atleast_2d(observations)
        x, y = obs[:, self.position], obs[:, self.position + 1]
        # Clamped onto the plan (np.minimum / np.maximum: np.clip's checks cost more than the sums here).
        col = np.maximum(np.minimum((x * self.width).astype(np.int64), self.width - 1), 0)
        row = np.maximum(np.minimum((y * self.height).astype(np.int64), self.height - 1), 0)
        load = (obs[:, self.loaded] > 0.5).astype(np.int64)
        state = (row * self.width + col) * 2 + load
        if not self.occupancy_bits:
            return state
        start = 8 + self.n_rays if self.robot_rays is None else self.robot_rays
        robot_rays = obs[:, start : start + self.n_rays]
        quarter = self.n_rays // 4
        # A neighbour centred one cell away meets the ray at 1 - radius < 1 m.
        near = robot_rays[:, [0, quarter, 2 * quarter, 3 * quarter]] * self.ray_range < 1.0
        bits = (near * np.array([1, 2, 4, 8])).sum(axis=1)
        return state * 16 + bits

    def to_dict(self) -> dict:
        return {"kind": self.kind, **asdict(self)}
