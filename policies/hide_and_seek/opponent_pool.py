"""One team from an opponent pool in a few self-play arenas, so the other team keeps meeting play it
has stopped seeing from the learner (fictitious self-play, as OpenAI Five's past selves).

In self-play the seekers learn against the hiders of the moment. In the sixth emergence run
(docs/experiments/2026-12-emergence.md) they held random hiders to 0.11 hidden at 20-25M agent-steps, then
specialised on the trained hiders' room-and-plank play and let random hiders stay hidden 0.56 by
the end. In the pool arenas the hiders' actions come instead from uniformly random play or from
a frozen copy of the learner taken earlier in training; the seekers there are the learner and
learn as everywhere else.

- :class:`TeamPool` (an SB3 ``VecEnvWrapper``) replaces the actions of one team's slots in the
  pool arenas; :class:`HiderPool` is the hiders' pool (for the seekers), :class:`SeekerPool` the
  seekers' (for the hiders: past seekers and the scripted raiders, so the hiders of the
  emergence ladder cannot settle on a weakness of one opponent, :mod:`policies.hide_and_seek.ladder`).
  :class:`HiderPool` replaces the actions of the pool arenas' hider slots. It draws each arena's opponent at the start of each rollout (random with probability
  ``random_share``, else one of the snapshots, uniformly), and an arena takes up its new
  opponent when its episode ends, so every episode is played against one opponent.
- :class:`PoolRolloutBuffer` (an SB3 ``RolloutBuffer``) leaves the steps of those replaced
  slots out of the minibatches: the learner never trains on actions it did not take.

The snapshots live in memory while training runs; :meth:`HiderPool.save` writes each one, once,
as a small file of its weights (``snapshot_<agent-steps>.pt``) and :meth:`HiderPool.load` reads
them back, so a training resumed from a checkpoint (``benchmarks/experiments/emergence.py``, which saves the
pool with each checkpoint) plays against the same past selves instead of starting its pool again.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.vec_env import VecEnvWrapper

from marl.files import write_atomic
from policies.random_policy import RandomPolicy

#: What played an arena's hiders: the learner itself, random play, or a snapshot of the learner.
LEARNER, RANDOM, PAST = "learner", "random", "past"


class TeamPool(VecEnvWrapper):
    """``venv`` (one slot per agent, ``n_agents`` per arena, arena after arena) with the agents of
    ``team`` (``"hider"`` or ``"seeker"``: those whose names start so) in ``arenas`` played by the
    pool (see the module docstring); ``env`` gives the agents' names and action spaces; ``seed``
    seeds the draws and the random play.

    ``scripted``: scripted team players by name (a class or function ``env -> player`` whose
    ``act`` reads its env's public state, :mod:`policies.hide_and_seek.scripted`), built once per
    pool arena on ``arena_envs[k]`` (the env of arena k, its state live as the vector env steps);
    drawn with probability ``scripted_share``, split evenly among them."""

    def __init__(self, venv, env, arenas, random_share: float, seed: int = 0, team: str = "hider",
                 scripted: dict | None = None, scripted_share: float = 0.0, arena_envs=None):  # fmt: skip
        super().__init__(venv)
        if team not in ("hider", "seeker"):
            raise ValueError(f"team: must be 'hider' or 'seeker', got {team!r}")
        agents = list(env.possible_agents)
        self.team = team
        self.n_agents = len(agents)
        self._offsets = [j for j, agent in enumerate(agents) if agent.startswith(team)]
        self.members = [agents[j] for j in self._offsets]
        self.arenas = sorted(int(k) for k in arenas)
        n_arenas = venv.num_envs // self.n_agents
        if any(not 0 <= k < n_arenas for k in self.arenas):
            raise ValueError(f"arenas: must lie in [0, {n_arenas}), got {self.arenas}")
        self.random_share = float(random_share)
        self.scripted_share = float(scripted_share) if scripted else 0.0
        if self.random_share + self.scripted_share > 1.0 + 1e-12:
            raise ValueError(f"random_share, scripted_share: must sum to at most 1, got {random_share!r} + {scripted_share!r}")
        if scripted and arena_envs is None:
            raise ValueError("arena_envs: scripted pool players need the arenas' envs")
        self.rng = np.random.default_rng(seed)
        self.random_players = {k: RandomPolicy(env, seed=seed + 1 + k) for k in self.arenas}
        self.scripted_names = list(scripted or {})
        self.scripted_players = {name: {k: make(arena_envs[k]) for k in self.arenas} for name, make in (scripted or {}).items()}
        # Steps into each pool arena's episode, counted here (reset when it ends): the seekers are frozen for the first prep_steps.
        self._prep_steps = env.unwrapped.config.prep_steps if hasattr(env.unwrapped, "config") else 0
        self._episode_step = {k: 0 for k in self.arenas}
        self.snapshots: list = []
        #: The learner's agent-steps when each snapshot was taken (their files' names), oldest first.
        self.snapshot_steps: list[int] = []
        self._on_disk: set[int] = set()  # the snapshots (by agent-steps) whose file holds this pool's copy
        #: Per pool arena: the opponent of the episode in play, the one drawn for its next episode,
        #: and the one its last finished episode was played against (see :meth:`finished_against`).
        first = (self.scripted_names[0], None) if self.scripted_names and self.random_share == 0 else (RANDOM, None)
        self.playing = {k: first for k in self.arenas}
        self._next = dict(self.playing)
        self._finished = {k: first[0] for k in self.arenas}
        self.replaced = np.zeros(venv.num_envs, dtype=bool)
        self._observations = None

    def snapshot(self, model) -> None:
        """Keep a frozen copy of ``model``'s policy (an SB3 algorithm's) as a pool opponent."""
        self._keep(model, model.policy.state_dict(), int(model.num_timesteps))

    def _keep(self, model, state_dict: dict, agent_steps: int) -> None:
        # A fresh policy of model's class and spaces holding a copy of those weights (no optimiser steps: rate 0).
        if not isinstance(model.action_space, (spaces.Discrete, spaces.MultiDiscrete)):
            raise ValueError(f"model: the pool's past selves act in discrete action spaces only (they are sampled as such), got {model.action_space}")
        frozen = model.policy_class(model.observation_space, model.action_space, lambda _: 0.0, **model.policy_kwargs)
        frozen.load_state_dict(state_dict)
        frozen.set_training_mode(False)
        self.snapshots.append(frozen)
        self.snapshot_steps.append(agent_steps)

    def save(self, folder) -> list[str]:
        """Write every snapshot not yet in ``folder`` there as ``snapshot_<agent-steps>.pt`` (its
        agent-steps and weights, atomically); returns all the snapshots' file names, oldest first,
        what :meth:`load` takes. Each file is written once (a snapshot never changes), so saving
        with every checkpoint costs one small file per new snapshot; a file of that name already
        there but not this pool's (left by a training that crashed before it recorded it) is replaced."""
        folder = Path(folder)
        names = []
        for frozen, steps in zip(self.snapshots, self.snapshot_steps):
            name = f"snapshot_{steps}.pt"
            if steps not in self._on_disk:
                content = {"agent_steps": steps, "state_dict": frozen.state_dict()}
                write_atomic(folder / name, lambda tmp, content=content: torch.save(content, tmp))
                self._on_disk.add(steps)
            names.append(name)
        return names

    def load(self, folder, names, model) -> None:
        """Add the snapshots :meth:`save` wrote as ``names`` in ``folder`` (oldest first) to the pool,
        as frozen policies of ``model``'s policy class and spaces (the training's learner)."""
        for name in names:
            content = torch.load(Path(folder) / name, map_location=model.device, weights_only=True)
            self._keep(model, content["state_dict"], int(content["agent_steps"]))
            self._on_disk.add(int(content["agent_steps"]))

    def draw(self) -> None:
        """Each pool arena's opponent for its next episode: random play with ``random_share``, a
        scripted player with ``scripted_share``, else a snapshot (none yet: scripted, or random)."""
        for k in self.arenas:
            u = self.rng.random()
            if u < self.random_share or (not self.snapshots and not self.scripted_names):
                self._next[k] = (RANDOM, None)
            elif u < self.random_share + self.scripted_share or not self.snapshots:
                self._next[k] = (self.scripted_names[int(self.rng.integers(len(self.scripted_names)))], None)
            else:
                self._next[k] = (PAST, self.snapshots[int(self.rng.integers(len(self.snapshots)))])

    def finished_against(self, k: int) -> str:
        """Who played the pool's team in arena ``k``'s last finished episode: LEARNER outside the pool."""
        return self._finished.get(k, LEARNER)

    def _slots(self, k: int) -> list[int]:
        return [k * self.n_agents + j for j in self._offsets]

    def reset(self):
        self._observations = self.venv.reset()
        self._episode_step = {k: 0 for k in self.arenas}
        self.playing = dict(self._next)
        return self._observations

    def step_async(self, actions) -> None:
        actions = np.array(actions, copy=True)
        self.replaced[:] = False
        past: dict[int, list] = {}  # per snapshot played (by id): its slots in every arena it plays
        for k, (kind, frozen) in self.playing.items():
            slots = self._slots(k)
            if kind in self.scripted_players and self.team == "seeker" and self._episode_step[k] < self._prep_steps:
                actions[slots] = 0  # frozen seekers: the env ignores their actions, so the script need not plan them
            elif kind == RANDOM or kind in self.scripted_players:
                player = self.random_players[k] if kind == RANDOM else self.scripted_players[kind][k]
                chosen = player.act({agent: None for agent in self.members})
                actions[slots] = np.stack([chosen[agent] for agent in self.members])
            else:
                past.setdefault(id(frozen), [frozen, []])[1].extend(slots)
            self.replaced[slots] = True
        for frozen, slots in past.values():  # one forward pass per snapshot, however many arenas it plays
            actions[slots] = _sample(frozen, self._observations[slots])
        self.venv.step_async(actions)

    def step_wait(self):
        observations, rewards, dones, infos = self.venv.step_wait()
        self._observations = observations
        for k in self.arenas:
            self._episode_step[k] += 1
            if dones[k * self.n_agents]:
                self._finished[k] = self.playing[k][0]
                self.playing[k] = self._next[k]
                self._episode_step[k] = 0
        return observations, rewards, dones, infos



def _sample(policy, observations: np.ndarray) -> np.ndarray:
    """Actions sampled from a frozen ``policy`` (in eval mode since it was kept) for a batch of
    ``observations``: what SB3's ``predict(..., deterministic=False)`` returns for discrete
    actions, without its per-call mode switch and conversions (a tenth of the emergence recipe's
    CPU when every pool arena called it); inference mode, whose tensors track no versions, costs
    less per operation than ``no_grad`` on these small batches."""
    with torch.inference_mode():
        return policy._predict(torch.as_tensor(observations, device=policy.device), deterministic=False).cpu().numpy()


class HiderPool(TeamPool):
    """The hiders of ``arenas`` played by random play or past selves (the seekers' opponent pool)."""

    def __init__(self, venv, env, arenas, random_share: float, seed: int = 0):
        super().__init__(venv, env, arenas, random_share, seed, team="hider")


class SeekerPool(TeamPool):
    """The seekers of ``arenas`` played by past selves or scripted seekers (the hiders' opponent pool)."""

    def __init__(self, venv, env, arenas, scripted: dict, scripted_share: float, arena_envs, seed: int = 0):
        super().__init__(venv, env, arenas, 0.0, seed, team="seeker", scripted=scripted, scripted_share=scripted_share,
                         arena_envs=arena_envs)  # fmt: skip


class PoolRolloutBuffer(RolloutBuffer):
    """SB3's rollout buffer whose minibatches leave out the steps marked with :meth:`leave_out`."""

    def reset(self) -> None:
        super().reset()
        self.trained = np.ones((self.buffer_size, self.n_envs), dtype=bool)

    def leave_out(self, slots: np.ndarray) -> None:
        """Leave ``slots`` (a bool per slot) of the step about to be added out of training."""
        self.trained[self.pos, np.asarray(slots, dtype=bool)] = False

    def get(self, batch_size: int | None = None):
        # As RolloutBuffer.get, over the kept steps only (in the flattened order: slot-major).
        assert self.full, ""
        if not self.generator_ready:
            for tensor in ("observations", "actions", "values", "log_probs", "advantages", "returns"):
                self.__dict__[tensor] = self.swap_and_flatten(self.__dict__[tensor])
            self.generator_ready = True
        kept = np.flatnonzero(self.trained.swapaxes(0, 1).reshape(-1))
        indices = kept[np.random.permutation(len(kept))]
        batch_size = batch_size or len(indices)
        for start in range(0, len(indices), batch_size):
            yield self._get_samples(indices[start : start + batch_size])
