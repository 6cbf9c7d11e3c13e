"""Discrete states for tabular learners, read from an env's observations.

A tabular learner needs a small finite state per agent. Each encoder here
maps one observation vector to an integer in ``range(n_states)``, using only
fields the env documents in its observation table, so the learner stays a
pure function of what the agent observes. Fields are found by name in the env's
``observation_layout`` (:class:`envs.base.ObservationLayout`) when the encoder is
built, and their positions are saved with it (``to_dict``), so a saved learner
reads its observations the way it was trained to.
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
        col = np.clip((x * self.width).astype(np.int64), 0, self.width - 1)
        row = np.clip((y * self.height).astype(np.int64), 0, self.height - 1)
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


@dataclass(frozen=True)
class HideAndSeekStateEncoder:
    """A coarse state of a ``hide_and_seek_v0`` agent, for tabular learners.

    State = (team, preparation phase, own position on a ``grid`` x ``grid`` coarse grid,
    heading quadrant, holding a box, sees an opponent, sees a box): 2 * 2 * grid^2 * 4 * 2 * 2 * 2
    states. n_agents, n_boxes: agents and boxes in the env (slots in the observation).
    fields: where the observation fields it reads start (``team``, ``preparation``,
    ``position``, ``heading``, ``holding``, ``agents``, ``boxes``) and the slot columns it
    reads (``agent_slot``, ``agent_team``, ``agent_visible``, ``box_slot``, ``box_visible``),
    from the env's layout; None: ``hide_and_seek_v0``'s, for encoders saved before
    the positions were recorded.
    """

    n_agents: int
    n_boxes: int
    grid: int = 4
    fields: dict | None = None

    kind = "hide_and_seek"

    #: ``hide_and_seek_v0``'s field positions (for encoders saved without ``fields``).
    V0_FIELDS = {"team": 0, "preparation": 1, "position": 3, "heading": 7, "holding": 9, "agents": 11,
                 "agent_slot": 6, "agent_team": 0, "agent_visible": 1, "box_slot": 9, "box_visible": 0}  # fmt: skip

    @classmethod
    def for_env(cls, env, grid: int = 4) -> "HideAndSeekStateEncoder":
        layout = env.observation_layout
        fields = {name: layout.start(name) for name in ("team", "preparation", "position", "heading", "holding", "agents", "boxes")}
        fields.update(
            agent_slot=len(layout.columns("agents")), agent_team=layout.column("agents", "team"),
            agent_visible=layout.column("agents", "visible"), box_slot=len(layout.columns("boxes")),
            box_visible=layout.column("boxes", "visible"),
        )  # fmt: skip
        return cls(len(env.possible_agents), env.config.n_boxes, grid, fields)

    @property
    def n_states(self) -> int:
        return 2 * 2 * self.grid * self.grid * 4 * 2 * 2 * 2

    def _where(self) -> dict:
        if self.fields is not None:
            return self.fields
        return {**self.V0_FIELDS, "boxes": self.V0_FIELDS["agents"] + 6 * (self.n_agents - 1)}

    def encode(self, observations: np.ndarray) -> np.ndarray:
        f = self._where()
        obs = np.atleast_2d(observations)
        team = (obs[:, f["team"]] > 0.5).astype(np.int64)
        prep = (obs[:, f["preparation"]] > 0.5).astype(np.int64)
        gx = np.clip((obs[:, f["position"]] * self.grid).astype(np.int64), 0, self.grid - 1)
        gy = np.clip((obs[:, f["position"] + 1] * self.grid).astype(np.int64), 0, self.grid - 1)
        cos_h, sin_h = obs[:, f["heading"]], obs[:, f["heading"] + 1]
        quadrant = ((np.arctan2(sin_h, cos_h) % (2 * np.pi)) // (np.pi / 2)).astype(np.int64) % 4
        holding = (obs[:, f["holding"]] > 0.5).astype(np.int64)
        width = f["agent_slot"]
        slots = obs[:, f["agents"] : f["agents"] + width * (self.n_agents - 1)].reshape(len(obs), -1, width)
        opponent = (slots[:, :, f["agent_team"]] > 0.5) != (team[:, None] == 1)
        sees_opponent = ((slots[:, :, f["agent_visible"]] > 0.5) & opponent).any(axis=1).astype(np.int64)
        width = f["box_slot"]
        boxes = obs[:, f["boxes"] : f["boxes"] + width * self.n_boxes].reshape(len(obs), -1, width)
        sees_box = (boxes[:, :, f["box_visible"]] > 0.5).any(axis=1).astype(np.int64) if self.n_boxes else np.zeros_like(team)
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
