"""stable-baselines3's ``VecEnv`` over our batched vector envs (:class:`envs.vector.ArenaVectorEnv`).

A thin adapter, living with the learner that needs it (``envs/`` never imports SB3):
SB3 wants ``reset() -> obs``, ``step_wait() -> (obs, rewards, dones, infos)`` with one
info dict per slot, the final observation of a finished episode in that slot's
``infos[i]["terminal_observation"]`` and ``"TimeLimit.truncated"`` set for time limits,
which is what our vector env's ``SAME_STEP`` autoreset gives in array form. Only the
slots of arenas that just finished carry anything in their info dicts.

Seeding follows SB3: ``seed(s)`` (which PPO calls with its own seed) applies at the next
``reset``, where arena k gets ``s + k``, as SuperSuit's ``ConcatVecEnv`` seeds copy k.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv


class SB3VectorEnv(VecEnv):
    """SB3's ``VecEnv`` interface to a gymnasium ``VectorEnv`` with same-step autoreset."""

    def __init__(self, venv):
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions = None
        self._pending_seed = None

    def seed(self, seed=None):
        self._pending_seed = seed
        return [seed] * self.num_envs

    def reset(self):
        seed, self._pending_seed = self._pending_seed, None
        observations, _ = self.venv.reset(seed=seed)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return observations

    def step_async(self, actions) -> None:
        self._actions = actions

    def step_wait(self):
        observations, rewards, terminations, truncations, infos = self.venv.step(self._actions)
        dones = terminations | truncations
        slot_infos = [{} for _ in range(self.num_envs)]
        if "final_obs" in infos:
            for i in np.flatnonzero(infos["_final_obs"]).tolist():
                info = slot_infos[i]
                info.update(infos["final_info"][i])
                info["terminal_observation"] = infos["final_obs"][i]
                info["TimeLimit.truncated"] = bool(truncations[i] and not terminations[i])
        return observations, rewards.astype(np.float32), dones, slot_infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name, indices=None):
        if attr_name == "render_mode":
            return [None] * len(self._indices(indices))
        value = getattr(self.venv, attr_name)
        return [value] * len(self._indices(indices))

    def set_attr(self, attr_name, value, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._indices(indices))

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices
