"""The curriculum's rewards of hide-and-seek's preparation phase (off by default: v1's game has none).

Two knobs of the env (:mod:`envs.hide_and_seek.config`) shape the hiders' reward while the
seekers are frozen, to make a fort worth learning before the seekers can punish an open door:
``fort_bonus``, paid once on the step preparation ends if the room is a fort then, and
``door_shaping``, a potential-based shaping (Ng, Harada and Russell 1999): each preparation
step pays that weight times the change of :func:`envs.hide_and_seek.forts.door_potential`,
so over preparation it sums to the weight times how much closer the planks came to covering
the doors. Both are read at reset, as every knob applies from the next episode.
"""

from __future__ import annotations

import numpy as np

from envs.hide_and_seek import forts


class PreparationShaping:
    """Mixin of the env: the preparation rewards above (the env calls ``_start_shaping`` at reset
    and ``_shape_preparation`` after every preparation step's rewards)."""

    def _start_shaping(self) -> None:
        self._shaping = (self._knob_values["fort_bonus"], self._knob_values["door_shaping"])
        self._potential = self._door_potential() if self._shaping[1] else 0.0

    def _door_potential(self) -> float:
        return forts.door_potential(self.room, self.config.wall_thickness, self._box_pos, self._box_angle, self.config.box_dimensions)

    @property
    def shapes_preparation(self) -> bool:
        """This episode has a preparation-shaping knob on (``fort_bonus``, ``door_shaping``, as at its reset)."""
        return self._shaping != (0.0, 0.0)

    def _shape_preparation(self, rewards: np.ndarray, team_return, ended: bool) -> None:
        """The curriculum's rewards of a preparation step (``ended``: its last), into the hiders'
        rewards and return: ``door_shaping`` times the change of the door potential, and
        ``fort_bonus`` on the step preparation ends if the room is a fort then."""
        (bonus, shaping), gain = self._shaping, 0.0
        if shaping:
            potential = self._door_potential()
            gain, self._potential = shaping * (potential - self._potential), potential
        if ended and self._fort:
            gain += bonus
        if gain:
            rewards[self._is_hider] += gain
            team_return[0] += gain  # the hiders' entry
