"""stable-baselines3's ``VecEnv`` over our batched vector envs (:class:`envs.vector.ArenaVectorEnv`).

A thin adapter, living with the learner that needs it (``envs/`` never imports SB3):
SB3 wants ``reset() -> obs``, ``step_wait() -> (obs, rewards, dones, infos)`` with one
info dict per slot, the final observation of a finished episode in that slot's
``infos[i]["terminal_observation"]`` and ``"TimeLimit.truncated"`` set for time limits,
which is what our vector env's ``SAME_STEP`` autoreset gives in array form. Only the
slots of arenas that just finished carry anything in their info dicts.

``truncation_is_terminal=True`` leaves ``"TimeLimit.truncated"`` out, so SB3 does not bootstrap a
time-limit end from the final observation's value: right for a game of fixed length whose
observation carries the time (hide-and-seek's self-play recipe, :mod:`policies.hide_and_seek.selfplay`, as
SuperSuit's wrapper, which never sets it, trained it).

:func:`sb3_vec_env` is the one line a user writes (``PPO("MlpPolicy",
sb3_vec_env(warehouse_v0.vector_env(num_envs=16)))``): it checks the vector env and sets torch
to one thread, saying so once, as the project's own learners do: on 2 cores SB3's PPO on the
batched warehouse took 2.3-2.5 CPU-s and 2.8-4.4 s for 20,480 agent-steps at one torch thread
and 10.6-17.5 CPU-s and 12-26 s at two (``docs/training.md``: a small network's matrices are too
small to share out, and the extra thread spins).

Seeding follows SB3: ``seed(s)`` (which PPO calls with its own seed) applies at the next
``reset``, where arena k gets ``s + k``, as SuperSuit's ``ConcatVecEnv`` seeds copy k.

:class:`SubprocSB3VectorEnv` spreads the arenas over worker processes (``marl train
--workers W``), with the same slots, seeds and trajectories as one process.
"""

from __future__ import annotations

import sys
from functools import partial

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env import VecEnv

_told_threads = False  # the one-thread notice is printed once per process


def sb3_vec_env(vector_env, truncation_is_terminal: bool = False, torch_threads: int | None = 1) -> "SB3VectorEnv":
    """stable-baselines3's ``VecEnv`` over a batched vector env (``warehouse_v0.vector_env(...)``).

    ``torch_threads``: torch's intra-op threads, set here because SB3's small networks train
    several times faster, in wall and in CPU time, on one thread than on two (see the module
    docstring); the change is printed once to stderr. None leaves torch as it is.
    ``truncation_is_terminal``: see :class:`SB3VectorEnv`.
    """
    if not isinstance(vector_env, VectorEnv) or getattr(vector_env, "autoreset_mode", None) != AutoresetMode.SAME_STEP:
        raise ValueError(
            f"vector_env: must be a gymnasium VectorEnv with same-step autoreset, as an env's vector_env(num_envs=...) "
            f"gives; got {type(vector_env).__name__} (a PettingZoo env trains through SuperSuit or SharedPPO)"
        )
    if torch_threads is not None:
        set_torch_threads(torch_threads)
    return SB3VectorEnv(vector_env, truncation_is_terminal)


def set_torch_threads(threads: int) -> None:
    """``torch.set_num_threads(threads)``, and once per process a line on stderr saying so when it changes."""
    global _told_threads
    import torch

    if not isinstance(threads, int) or isinstance(threads, bool) or threads < 1:
        raise ValueError(f"torch_threads: must be an integer >= 1 or None, got {threads!r}")
    before = torch.get_num_threads()
    if before == threads:
        return
    torch.set_num_threads(threads)
    if not _told_threads:
        _told_threads = True
        print(
            f"marl-arena: torch set to {threads} thread (it had {before}): SB3's small networks train faster so "
            "(docs/training.md); pass torch_threads=None to keep torch's own setting",
            file=sys.stderr,
        )


class SB3VectorEnv(VecEnv):
    """SB3's ``VecEnv`` interface to a gymnasium ``VectorEnv`` with same-step autoreset."""

    def __init__(self, venv, truncation_is_terminal: bool = False):
        self.venv = venv
        self.truncation_is_terminal = bool(truncation_is_terminal)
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
                if not self.truncation_is_terminal:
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


def _worker(remote, parent_remote, make_venv) -> None:
    """One worker process: an :class:`SB3VectorEnv` of its own arenas, driven over a pipe."""
    parent_remote.close()
    vec = SB3VectorEnv(make_venv.var())
    while True:
        try:
            command, data = remote.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if command == "step":
            vec.step_async(data)
            remote.send(vec.step_wait())
        elif command == "reset":
            vec.seed(data)
            remote.send(vec.reset())
        elif command == "spaces":
            remote.send((vec.num_envs, vec.observation_space, vec.action_space))
        elif command == "close":
            vec.close()
            remote.close()
            break


class SubprocSB3VectorEnv(VecEnv):
    """``workers`` processes, each stepping its share of the arenas as one batched vector env.

    Arena k of the whole is arena ``k - w * per_worker`` of worker w, seeded ``seed + k``, so
    the slots, seeds and trajectories are those of one :class:`SB3VectorEnv` over all the
    arenas: more workers change the wall-clock time, never what is learned. ``make_venv(n)``
    builds a batched vector env of n arenas (it is pickled to the workers, so it must be
    importable by reference, as ``functools.partial`` of a module function is).
    """

    def __init__(self, make_venv, num_arenas: int, workers: int):
        import multiprocessing as mp

        from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

        if not 1 <= workers <= num_arenas:
            raise ValueError(f"workers: must lie in [1, {num_arenas}] (at most one per arena), got {workers}")
        if num_arenas % workers:
            raise ValueError(f"workers: must divide the {num_arenas} arenas evenly, got {workers}")
        self.per_worker = num_arenas // workers
        context = mp.get_context("forkserver")
        self.remotes, work_remotes = zip(*[context.Pipe() for _ in range(workers)])
        self.processes = []
        for work_remote, remote in zip(work_remotes, self.remotes):
            fn = CloudpickleWrapper(partial(make_venv, self.per_worker))
            process = context.Process(target=_worker, args=(work_remote, remote, fn), daemon=True)
            process.start()
            self.processes.append(process)
            work_remote.close()
        self.remotes[0].send(("spaces", None))
        slots, observation_space, action_space = self.remotes[0].recv()
        self.slots_per_worker = slots
        super().__init__(slots * workers, observation_space, action_space)
        self._pending_seed = None
        self.closed = False

    def seed(self, seed=None):
        self._pending_seed = seed
        return [seed] * self.num_envs

    def reset(self):
        seed, self._pending_seed = self._pending_seed, None
        for w, remote in enumerate(self.remotes):
            remote.send(("reset", None if seed is None else seed + w * self.per_worker))
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return np.concatenate([remote.recv() for remote in self.remotes])

    def step_async(self, actions) -> None:
        n = self.slots_per_worker
        for w, remote in enumerate(self.remotes):
            remote.send(("step", actions[w * n : (w + 1) * n]))

    def step_wait(self):
        results = [remote.recv() for remote in self.remotes]
        observations, rewards, dones, infos = zip(*results)
        return np.concatenate(observations), np.concatenate(rewards), np.concatenate(dones), [i for part in infos for i in part]

    def close(self) -> None:
        if self.closed:
            return
        for remote in self.remotes:
            remote.send(("close", None))
        for process in self.processes:
            process.join(timeout=30)
        self.closed = True

    def get_attr(self, attr_name, indices=None):
        if attr_name == "render_mode":
            return [None] * (self.num_envs if indices is None else len(list(indices)))
        raise AttributeError(f"{attr_name}: not available across worker processes")

    def set_attr(self, attr_name, value, indices=None) -> None:
        raise AttributeError(f"{attr_name}: not settable across worker processes")

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        raise AttributeError(f"{method_name}: not callable across worker processes")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * (self.num_envs if indices is None else len(list(indices)))
