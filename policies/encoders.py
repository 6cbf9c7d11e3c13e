"""Discrete states for tabular learners, read from an env's observations.

A tabular learner needs a small finite state per agent. Each encoder here
maps one observation vector to an integer in ``range(n_states)``, using only
fields the env documents in its observation table, so the learner stays a
pure function of what the agent observes.
"""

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
    n_rays, ray_range: the env's range-finder settings (where the robot rays sit).

    Index = ((row * width + col) * 2 + load) * (16 if occupancy_bits else 1) + bits.
    """

    height: int
    width: int
    occupancy_bits: bool = False
    n_rays: int = 8
    ray_range: float = 5.0

    kind = "warehouse"

    def __post_init__(self) -> None:
        if self.occupancy_bits and (self.n_rays == 0 or self.n_rays % 4):
            raise ValueError(
                f"occupancy_bits: needs the env's n_rays to be a positive multiple of 4 (rays due "
                f"E, N, W, S), got n_rays={self.n_rays}"
            )

    @classmethod
    def for_env(cls, env, occupancy_bits: bool = False) -> "WarehouseStateEncoder":
        cfg = env.config
        return cls(env.plan.height, env.plan.width, occupancy_bits, cfg.n_rays, cfg.ray_range)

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
        col = np.clip((obs[:, 0] * self.width).astype(np.int64), 0, self.width - 1)
        row = np.clip((obs[:, 1] * self.height).astype(np.int64), 0, self.height - 1)
        load = (obs[:, 4] > 0.5).astype(np.int64)
        state = (row * self.width + col) * 2 + load
        if not self.occupancy_bits:
            return state
        robot_rays = obs[:, 8 + self.n_rays : 8 + 2 * self.n_rays]
        quarter = self.n_rays // 4
        # A neighbour centred one cell away meets the ray at 1 - radius < 1 m.
        near = robot_rays[:, [0, quarter, 2 * quarter, 3 * quarter]] * self.ray_range < 1.0
        bits = (near * np.array([1, 2, 4, 8])).sum(axis=1)
        return state * 16 + bits

    def to_dict(self) -> dict:
        return {"kind": self.kind, **asdict(self)}


@dataclass(frozen=True)
class HideAndSeekStateEncoder:
    """A coarse state of a ``hide_and_seek_v0`` agent, for tabular learners.

    State = (team, preparation phase, own position on a ``grid`` x ``grid`` coarse grid,
    heading quadrant, holding a box, sees an opponent, sees a box): 2 * 2 * grid^2 * 4 * 2 * 2 * 2
    states. n_agents: agents in the env (slots in the observation). Reads the fields
    of the env's observation table: team 0, preparation 1, position 3-4, heading
    7-8, holding 9, then one 6-wide slot per other agent (team, visible, ...) and
    one 9-wide slot per box (visible, ...).
    """

    n_agents: int
    n_boxes: int
    grid: int = 4

    kind = "hide_and_seek"

    @classmethod
    def for_env(cls, env, grid: int = 4) -> "HideAndSeekStateEncoder":
        return cls(len(env.possible_agents), env.config.n_boxes, grid)

    @property
    def n_states(self) -> int:
        return 2 * 2 * self.grid * self.grid * 4 * 2 * 2 * 2

    def encode(self, observations: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(observations)
        team = (obs[:, 0] > 0.5).astype(np.int64)
        prep = (obs[:, 1] > 0.5).astype(np.int64)
        gx = np.clip((obs[:, 3] * self.grid).astype(np.int64), 0, self.grid - 1)
        gy = np.clip((obs[:, 4] * self.grid).astype(np.int64), 0, self.grid - 1)
        quadrant = ((np.arctan2(obs[:, 8], obs[:, 7]) % (2 * np.pi)) // (np.pi / 2)).astype(np.int64) % 4
        holding = (obs[:, 9] > 0.5).astype(np.int64)
        slots = obs[:, 11 : 11 + 6 * (self.n_agents - 1)].reshape(len(obs), -1, 6)
        opponent = (slots[:, :, 0] > 0.5) != (team[:, None] == 1)
        sees_opponent = ((slots[:, :, 1] > 0.5) & opponent).any(axis=1).astype(np.int64)
        box_start = 11 + 6 * (self.n_agents - 1)
        boxes = obs[:, box_start : box_start + 9 * self.n_boxes].reshape(len(obs), -1, 9)
        sees_box = (boxes[:, :, 0] > 0.5).any(axis=1).astype(np.int64) if self.n_boxes else np.zeros_like(team)
        index = team
        for value, size in ((prep, 2), (gy, self.grid), (gx, self.grid), (quadrant, 4), (holding, 2), (sees_opponent, 2), (sees_box, 2)):
            index = index * size + value
        return index

    def to_dict(self) -> dict:
        return {"kind": self.kind, **asdict(self)}


ENCODERS = {WarehouseStateEncoder.kind: WarehouseStateEncoder, HideAndSeekStateEncoder.kind: HideAndSeekStateEncoder}


def encoder_from_dict(data: dict):
    """Rebuild an encoder saved with ``to_dict``."""
    data = dict(data)
    kind = data.pop("kind", None)
    if kind not in ENCODERS:
        raise ValueError(f"encoder: unknown kind {kind!r}; known kinds are {sorted(ENCODERS)}")
    return ENCODERS[kind](**data)


def encoder_for_env(env, **kwargs):
    """The encoder that fits ``env`` (by its metadata name)."""
    name = env.metadata["name"]
    if name.startswith("warehouse"):
        return WarehouseStateEncoder.for_env(env, **kwargs)
    if name.startswith("hide_and_seek"):
        return HideAndSeekStateEncoder.for_env(env, **kwargs)
    raise ValueError(f"env: no tabular state encoder for {name!r}; encoders exist for {sorted(ENCODERS)}")
