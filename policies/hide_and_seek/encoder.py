"""A coarse tabular state of a hide-and-seek agent, read from its observation (see :mod:`policies.encoders`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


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
