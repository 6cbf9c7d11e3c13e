"""The curriculum's rewards of hide-and-seek's preparation phase (off by default: v1's game has none).

Three knobs of the env (:mod:`envs.hide_and_seek.config`) shape the hiders' reward while the
seekers are frozen, to make a fort worth learning before the seekers can punish an open door:
``fort_bonus``, paid once on the step preparation ends if the room is a fort then, and two
potential-based shapings (Ng, Harada and Russell 1999): each preparation step pays the weight
times the change of a potential, so over preparation it sums to the weight times how much the
potential grew. ``door_shaping``'s potential is :func:`envs.hide_and_seek.forts.door_potential`
(how close the planks are to covering the doors), ``room_shaping``'s the share of hiders in
their room (a covered door pays the first whoever is inside). All are read at reset, as every
knob applies from the next episode.
"""

from __future__ import annotations

import numpy as np

from envs.hide_and_seek import forts


class PreparationShaping:
    """Mixin of :class:`envs.hide_and_seek.arenas.HideAndSeekArenas`: the preparation rewards above,
    arena by arena (only arenas whose episode has a knob on pay them)."""

    def start_shaping(self, k: int, fort_bonus: float, door_shaping: float, room_shaping: float = 0.0) -> None:
        """Arena k's episode pays ``fort_bonus``, ``door_shaping`` and ``room_shaping`` (the knobs at its reset)."""
        self.shaping[k] = (fort_bonus, door_shaping, room_shaping)
        self.potential[k] = [potential(k) if weight else 0.0 for weight, potential in self._shapings(k)]

    def _shapings(self, k: int) -> tuple:
        """Arena k's potential-based shapings: (weight, potential function), in ``potential``'s column order."""
        return (self.shaping[k, 1], self.door_potential), (self.shaping[k, 2], self.room_potential)

    def door_potential(self, k: int) -> float:
        cfg = self.config
        box = self.box_state[k]
        return forts.door_potential(self.rooms[k], cfg.wall_thickness, box[:, :2], box[:, 4], cfg.box_dimensions)

    def room_potential(self, k: int) -> float:
        """The share of arena k's hiders standing in their room (0 without a room)."""
        room = self.rooms[k]
        return float(room.contains(self.agent_state[k, self.is_hider, :2]).mean()) if room is not None else 0.0

    def shapes_preparation(self, k: int) -> bool:
        """Arena k's episode has a preparation-shaping knob on (``fort_bonus``, ``door_shaping``, ``room_shaping``, as at its reset)."""
        return bool(self.shaping[k].any())

    def shape_preparation(self, k: int, rewards: np.ndarray, ended: bool) -> None:
        """The curriculum's rewards of arena k's preparation step (``ended``: its last), into its
        hiders' ``rewards`` (N,) and return: ``door_shaping`` and ``room_shaping`` times the change of
        their potentials, and ``fort_bonus`` on the step preparation ends if the room is a fort then."""
        gain = 0.0
        for j, (weight, potential_of) in enumerate(self._shapings(k)):
            if weight:
                potential = potential_of(k)
                gain, self.potential[k, j] = gain + float(weight) * (potential - float(self.potential[k, j])), potential
        if ended and self.fort[k]:
            gain += float(self.shaping[k, 0])
        if gain:
            rewards[self.is_hider] += gain
            self.team_return[k, 0] += gain  # the hiders' entry
