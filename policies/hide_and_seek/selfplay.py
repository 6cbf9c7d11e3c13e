"""The self-play recipe for hide-and-seek: one shared PPO network (the team is an observation
feature) whose critic reads the env's unmasked ``state()``, with entropy, learning-rate and
curriculum schedules and the emergence statistics logged as training goes.

- :class:`StateObservations` (a PettingZoo wrapper) appends ``env.state()`` to every
  agent's observation, so SB3 sees ``[own observation | full state]``;
- :class:`StateCriticPolicy` (an SB3 ``ActorCriticPolicy``) gives the actor only the
  first ``actor_size`` inputs (the state part is multiplied by zero before the actor's
  network) and the critic all of them: an asymmetric actor-critic, as in OpenAI's
  hide-and-seek, where the critic sees what the agents cannot. At play time only the
  actor runs, so :class:`policies.ppo.SharedPPO` pads a bare observation with zeros;
- :func:`selfplay_model` builds SB3's PPO with the horizon-sized discount and batches of
  :class:`SelfPlayConfig` (PPOConfig's fields with the recipe's defaults, and its schedules) on
  the batched vector env (:class:`envs.vector.ArenaVectorEnv` ``with_state``: the same
  ``[own observation | full state]`` slots as StateObservations, with no per-agent dicts),
  or on SuperSuit over StateObservations copies (``batched=False``);
- :func:`policies.hide_and_seek.schedules.schedules` (an SB3 callback, in its own module) anneals the entropy bonus and the curriculum's knobs
  (``box_at_door_probability``, any other the env lists) and records every finished episode's emergence figures
  (hidden fraction, fort, chase share, box movement in preparation, grabs and locks per
  team, the hiders' return) into a :class:`policies.training.Curve` and TensorBoard.

``SelfPlayConfig(team_networks=True)`` gives each team its own hidden layers inside the
same model (:mod:`policies.hide_and_seek.team_networks`), instead of one network with the team as a feature;
``SelfPlayConfig(pool_share=x)`` has the hiders of a share x of the arenas played by random play or past
selves (:mod:`policies.hide_and_seek.opponent_pool`), so the seekers keep meeting more than today's hiders.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from gymnasium import spaces

from marl.validation import check_number, is_number
from policies.ppo import PPOConfig, activation_module


def StateObservations(env):
    """``env`` whose observations end with ``env.state()`` (the same for every agent)."""
    from pettingzoo.utils.wrappers import BaseParallelWrapper

    class Wrapped(BaseParallelWrapper):
        def __init__(self, inner):
            super().__init__(inner)
            obs_space, state_space = inner.observation_space(inner.possible_agents[0]), inner.state_space
            self.actor_size = int(obs_space.shape[0])
            self._space = spaces.Box(
                np.concatenate([obs_space.low, state_space.low]), np.concatenate([obs_space.high, state_space.high]),
                dtype=np.float32,
            )

        def observation_space(self, agent):
            return self._space

        def _join(self, observations):
            state = self.env.state()
            return {agent: np.concatenate([obs, state]) for agent, obs in observations.items()}

        def reset(self, seed=None, options=None):
            observations, infos = self.env.reset(seed=seed, options=options)
            return self._join(observations), infos

        def step(self, actions):
            observations, *rest = self.env.step(actions)
            return (self._join(observations), *rest)

    return Wrapped(env)


def _masked_flatten_class():
    import torch
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class MaskedFlatten(BaseFeaturesExtractor):
        """The observation with everything past ``keep`` set to 0 (the actor's view)."""

        def __init__(self, observation_space, keep: int):
            size = int(np.prod(observation_space.shape))
            super().__init__(observation_space, size)
            mask = torch.zeros(size)
            mask[:keep] = 1.0
            self.register_buffer("mask", mask)

        def forward(self, observations):
            return observations.flatten(1) * self.mask

    return MaskedFlatten


def _state_critic_policy_class():
    from policies.lean_policy import LeanActorCriticPolicy

    class StateCriticPolicy(LeanActorCriticPolicy):
        """Actor on the first ``actor_size`` inputs, critic on all of them (see the module docstring)."""

        def __init__(self, *args, actor_size: int, team_feature: int | None = None, **kwargs):
            self.actor_input_size = int(actor_size)
            if team_feature is not None and not 0 <= int(team_feature) < self.actor_input_size:
                # The team rows are read off the actor's inputs for both actor and critic (_latents).
                raise ValueError(f"team_feature: must lie in the actor's inputs [0, {self.actor_input_size}), got {team_feature!r}")
            self.team_feature = team_feature
            kwargs["share_features_extractor"] = False
            super().__init__(*args, **kwargs)

        def _build_mlp_extractor(self) -> None:
            if self.team_feature is None:
                return super()._build_mlp_extractor()
            from policies.hide_and_seek.team_networks import team_split_mlp_class

            self.mlp_extractor = team_split_mlp_class()(
                self.features_dim, self.net_arch, self.activation_fn, self.device, self.team_feature
            )

        def _latents(self, obs):
            if self.team_feature is None:
                return super()._latents(obs)
            pi_features, vf_features = self.extract_features(obs)
            return self.mlp_extractor.forward_both(pi_features, vf_features)  # the team rows read once for both

        def make_features_extractor(self):
            # The first call builds the actor's extractor, the second the critic's.
            if not hasattr(self, "_built_actor_extractor"):
                self._built_actor_extractor = True
                return _masked_flatten_class()(self.observation_space, self.actor_input_size)
            return super().make_features_extractor()

    return StateCriticPolicy


StateCriticPolicy = _state_critic_policy_class()


@dataclass(frozen=True)
class SelfPlayConfig(PPOConfig):
    """PPO hyper-parameters and schedules of hide_and_seek_v1's self-play recipe (the emergence benchmark).

    The fields of :class:`policies.ppo.PPOConfig` mean what they mean there; the defaults here are
    the recipe's: 16 arenas x 80 steps per rollout (one episode), minibatch 1,280, 4 epochs,
    gamma 0.98 (a horizon of about the 48 play steps), hidden layers 128-128. Why each default is
    what it is, with the runs that set it: ``docs/experiments/2026-12-emergence.md``.

    final_learning_rate: the learning rate falls linearly from ``learning_rate`` to this over the budget.
    final_ent_coef: the entropy bonus falls linearly from ``ent_coef`` to this over the budget.
    curriculum: ``(knob, start, end)`` or ``(knob, start, end, share)`` per curriculum knob of the
        env (its ``knobs``): linear from start to end over the first ``share`` (default
        ``curriculum_share``) of the curriculum's clock, set on every curriculum arena at each rollout.
    curriculum_share: the share of the clock over which a knob without its own share reaches its end.
    curriculum_gate: ``(record key, threshold, episodes)``: the clock runs only while the mean of that
        figure (:data:`EPISODE_FIGURES`) over the last ``episodes`` curriculum episodes is at least
        ``threshold`` (a reverse curriculum); None: the clock is training's own agent-steps.
    default_game_share: the share of arenas (the last ones) that play the default game once the
        clock has run ``default_game_clock`` agent-steps; the gate reads only the other arenas.
    default_game_clock: agent-steps of clock before the default-game arenas start.
    team_networks: one set of hidden layers per team (:mod:`policies.hide_and_seek.team_networks`)
        instead of one shared set with the team as an input.
    advantage_groups: standardise the curriculum arenas' and the default-game arenas' advantages
        apart after each rollout (before SB3's per-minibatch normalisation).
    pool_share: the share of arenas (the last ones, among the default-game arenas) whose hiders
        are an opponent pool (:mod:`policies.hide_and_seek.opponent_pool`) playing the default
        game from the first step; the learner trains only its seekers there. 0: pure self-play.
    pool_random_share: the chance that a pool episode's hiders are random play, else a past snapshot.
    pool_snapshot_every: agent-steps between the snapshots of the learner the pool keeps.
    ladder: None (the curriculum above), or the rungs of a reverse curriculum gated on success
        (:mod:`policies.hide_and_seek.ladder`: ``(name, ((knob, value), ...)[, fort_gate])`` per rung); the
        curriculum arenas play the ladder's rung and ``curriculum`` / ``curriculum_gate`` are unused.
    ladder_gate: ``(advance, retreat, episodes)`` of the ladder (:class:`policies.hide_and_seek.ladder.Ladder`).
    seeker_pool_share: the share of arenas (the last curriculum arenas) whose seekers are an opponent
        pool (:class:`policies.hide_and_seek.opponent_pool.SeekerPool`): past seekers and the
        ``seeker_pool_scripted`` players (names of the env's scripted opponents, drawn with
        ``seeker_pool_scripted_share``); the learner trains only its hiders there.
    lock_prior: the first policy's chance, each step, of each value of the lock component but
        "nothing" (lock, and unlock where there is one), set through the action layer's bias; None:
        SB3's even start (a third each under v1's rule). An even start locks a plank within a few
        steps of the start, where it lies, and a locked plank is frozen short of the door.
    """

    n_envs: int = 16
    n_steps: int = 80
    batch_size: int = 1280
    n_epochs: int = 4
    learning_rate: float = 3e-4
    gamma: float = 0.98
    ent_coef: float = 0.02
    net_arch: tuple[int, ...] = (128, 128)
    activation: str = "tanh"  # the recipe's runs were trained with it (PPOConfig's default is now ReLU)
    final_learning_rate: float = 1e-4
    final_ent_coef: float = 0.005
    curriculum: tuple[tuple, ...] = (
        ("hider_room_probability", 1.0, 0.0),
        ("box_at_door_probability", 1.0, 0.0),
        ("box_door_distance", 0.2, 4.0, 0.5),
        ("box_door_min_distance", 0.12, 0.12),
        ("hider_behind_box_probability", 1.0, 0.0, 0.5),
        ("fort_bonus", 30.0, 0.0, 0.8),
    )
    curriculum_share: float = 0.7
    curriculum_gate: tuple | None = ("fort", 0.15, 400)
    default_game_share: float = 0.125
    default_game_clock: int = 2_000_000
    team_networks: bool = True
    advantage_groups: bool = False
    pool_share: float = 0.125
    pool_random_share: float = 0.5
    pool_snapshot_every: int = 2_000_000
    ladder: tuple | None = None
    ladder_gate: tuple = (0.7, 0.3, 150)
    seeker_pool_share: float = 0.0
    seeker_pool_scripted: tuple[str, ...] = ("raiding", "raiding-around-boxes")
    seeker_pool_scripted_share: float = 0.5
    lock_prior: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.lock_prior is not None:
            check_number("lock_prior", self.lock_prior, 1e-4, 0.5)
        if not isinstance(self.advantage_groups, bool):
            raise ValueError(f"advantage_groups: must be True or False, got {self.advantage_groups!r}")
        check_number("final_learning_rate", self.final_learning_rate, 1e-12, 10.0)
        check_number("final_ent_coef", self.final_ent_coef, 0.0, 10.0)
        check_number("curriculum_share", self.curriculum_share, 1e-9, 1.0)
        check_number("default_game_share", self.default_game_share, 0.0, 1.0)
        check_number("default_game_clock", self.default_game_clock, 0, 10**15, integer=True)
        check_number("pool_share", self.pool_share, 0.0, 1.0)
        if self.pool_arenas > self.n_envs - self.curriculum_arenas:
            raise ValueError(f"pool_share: its {self.pool_arenas} arenas (round(pool_share * n_envs)) must be among the "
                             f"{self.n_envs - self.curriculum_arenas} default-game arenas (round(default_game_share * n_envs)), "
                             f"got pool_share={self.pool_share!r} with default_game_share={self.default_game_share!r}")  # fmt: skip
        check_number("pool_random_share", self.pool_random_share, 0.0, 1.0)
        check_number("seeker_pool_share", self.seeker_pool_share, 0.0, 1.0)
        check_number("seeker_pool_scripted_share", self.seeker_pool_scripted_share, 0.0, 1.0)
        if self.seeker_pool_arenas > self.curriculum_arenas:
            raise ValueError(f"seeker_pool_share: its {self.seeker_pool_arenas} arenas must be among the {self.curriculum_arenas} "
                             f"curriculum arenas, got seeker_pool_share={self.seeker_pool_share!r}")  # fmt: skip
        if self.ladder is not None:
            from policies.hide_and_seek.ladder import Ladder, Rung

            Ladder([Rung.from_json(r) for r in self.ladder], *self.ladder_gate)  # raises, naming the rung or the setting
        check_number("pool_snapshot_every", self.pool_snapshot_every, 1, 10**15, integer=True)
        for entry in self.curriculum:
            if not (isinstance(entry, (tuple, list)) and len(entry) in (3, 4) and isinstance(entry[0], str)
                    and all(is_number(v) for v in entry[1:])):  # fmt: skip
                raise ValueError(f"curriculum: every entry must be (knob name, start, end) or (knob name, start, end, share), got {entry!r}")
            if len(entry) == 4:
                check_number(f"curriculum[{entry[0]!r}] share", entry[3], 1e-9, 1.0)
        gate = self.curriculum_gate
        if gate is not None:
            if not (isinstance(gate, (tuple, list)) and len(gate) == 3 and gate[0] in EPISODE_FIGURES and is_number(gate[1])):
                raise ValueError(f"curriculum_gate: must be None or (one of {list(EPISODE_FIGURES)}, threshold, episodes), got {gate!r}")
            check_number("curriculum_gate episodes", gate[2], 1, 10**6, integer=True)

    @classmethod
    def from_dict(cls, fields: dict) -> "SelfPlayConfig":
        """From JSON (a run.json's ``selfplay``): lists come back as tuples."""
        fields = dict(fields)
        if "curriculum" in fields:
            fields["curriculum"] = tuple(tuple(entry) for entry in fields["curriculum"])
        if fields.get("curriculum_gate") is not None:
            fields["curriculum_gate"] = tuple(fields["curriculum_gate"])
        if fields.get("ladder") is not None:
            fields["ladder"] = tuple((name, tuple(tuple(pair) for pair in knobs), *gate) for name, knobs, *gate in fields["ladder"])
        for name in ("ladder_gate", "seeker_pool_scripted"):
            if name in fields:
                fields[name] = tuple(fields[name])
        return super().from_dict(fields)

    @property
    def curriculum_arenas(self) -> int:
        """How many arenas (the first ones) follow the curriculum; the others play its end."""
        return self.n_envs - int(round(self.default_game_share * self.n_envs))

    @property
    def seeker_pool_arenas(self) -> int:
        """How many arenas (the last curriculum arenas) have their seekers played by the seekers' pool."""
        return int(round(self.seeker_pool_share * self.n_envs))

    @property
    def pool_arenas(self) -> int:
        """How many arenas (the last ones) have their hiders played by the opponent pool."""
        return int(round(self.pool_share * self.n_envs))

    def knobs_at(self, progress: float) -> dict[str, float]:
        """Every curriculum knob's value when ``progress`` (agent-steps done / budget) of training is done."""
        knobs = {}
        for name, start, end, *share in self.curriculum:
            knobs[name] = _linear(start, end, progress / (share[0] if share else self.curriculum_share))
        return knobs

    def learning_rate_at(self, progress: float) -> float:
        """The learning rate when ``progress`` (agent-steps done / budget) of training is done."""
        return _linear(self.learning_rate, self.final_learning_rate, progress)

    def ppo_kwargs(self) -> dict:
        """SB3 PPO's keywords for these fields (the learning rate as the annealing schedule over
        one ``learn()`` call; :func:`policies.hide_and_seek.schedules.schedules` sets it from the budget across calls)."""
        return {
            "learning_rate": lambda remaining: self.learning_rate_at(1.0 - remaining),
            **{f.name: getattr(self, f.name) for f in fields(PPOConfig) if f.name not in ("n_envs", "net_arch", "activation", "learning_rate")},
        }


def _linear(start: float, end: float, progress_done: float) -> float:
    return start + (end - start) * min(1.0, max(0.0, progress_done))


def state_vector_env(env_fn, num_envs: int):
    """``num_envs`` arenas of ``env_fn()`` as a batched vector env whose slots end with ``state()``
    (:class:`envs.vector.ArenaVectorEnv` with ``with_state``: StateObservations' vector, value for value)."""
    from envs.vector import ArenaVectorEnv

    return ArenaVectorEnv(env_fn, num_envs, with_state=True)


def selfplay_model(env_fn, config: SelfPlayConfig, seed: int = 0, tensorboard_log: str | None = None, batched: bool = True):
    """SB3 PPO with :class:`StateCriticPolicy` over ``config.n_envs`` arenas of ``env_fn()``; returns (model, vec_env).

    ``batched`` (the default): the arenas are one :class:`envs.vector.ArenaVectorEnv` with the state
    in every slot, through :class:`policies.sb3_vec_env.SB3VectorEnv`; False: SuperSuit over
    :func:`StateObservations` copies (any PettingZoo env with ``state()``). Both give the same slots,
    observations and seeds.
    """
    import torch
    from stable_baselines3 import PPO

    from policies.ppo import make_vec_env

    torch.set_num_threads(1)
    if batched:
        from stable_baselines3.common.vec_env import VecMonitor

        from policies.sb3_vec_env import SB3VectorEnv

        # The game has a fixed length and the time is in the observation and the state: its last
        # step ends it, with nothing to bootstrap from (as SuperSuit's path always treated it).
        arenas = state_vector_env(env_fn, config.n_envs)
        vec = SB3VectorEnv(arenas, truncation_is_terminal=True)
        vec.seed(seed)
        vec = VecMonitor(vec)
        actor_size, probe = arenas.actor_size, arenas.envs[0]
    else:
        probe = StateObservations(env_fn())
        actor_size = probe.actor_size
        vec = make_vec_env(lambda: StateObservations(env_fn()), config.n_envs, seed)
    extra = {}
    if config.pool_arenas:
        from policies.hide_and_seek.opponent_pool import HiderPool, PoolRolloutBuffer

        arenas = range(config.n_envs - config.pool_arenas, config.n_envs)
        vec = HiderPool(vec, probe, arenas, config.pool_random_share, seed=seed)
        extra["rollout_buffer_class"] = PoolRolloutBuffer
    if config.seeker_pool_arenas:
        from policies.hide_and_seek.opponent_pool import PoolRolloutBuffer, SeekerPool
        from policies.registry import opponents

        players = opponents(probe)
        unknown = [name for name in config.seeker_pool_scripted if name not in players or players[name].team != "seeker"]
        if unknown:
            allowed = sorted(n for n, p in players.items() if p.team == "seeker")
            raise ValueError(f"seeker_pool_scripted: {unknown} are not scripted seekers of this env; allowed: {allowed}")
        arenas = range(config.curriculum_arenas - config.seeker_pool_arenas, config.curriculum_arenas)
        vec = SeekerPool(vec, probe, arenas, {name: players[name] for name in config.seeker_pool_scripted},
                         config.seeker_pool_scripted_share, base_envs(vec), seed=seed + 7)  # fmt: skip
        extra["rollout_buffer_class"] = PoolRolloutBuffer
    model = PPO(
        StateCriticPolicy,
        vec,
        **extra,
        policy_kwargs={"actor_size": actor_size, "net_arch": list(config.net_arch),
                       "activation_fn": activation_module(config.activation), **_team_kwargs(probe, config)},  # fmt: skip
        tensorboard_log=tensorboard_log,
        seed=seed,
        device="cpu",
        verbose=0,
        **config.ppo_kwargs(),
    )
    if config.lock_prior is not None:
        set_lock_prior(model.policy, probe.action_space(probe.possible_agents[0]).nvec, config.lock_prior)
    return model, vec


def set_lock_prior(policy, nvec, chance: float) -> None:
    """Bias the action layer so that the lock component (the last of ``nvec``) takes each value but 0
    with probability ``chance`` while the layer's weights are still near zero (SB3 starts them at a
    scale of 0.01): log-probabilities as the bias of that component's logits."""
    import numpy as np
    import torch

    values = int(nvec[-1])
    probabilities = np.array([1.0 - (values - 1) * chance] + [chance] * (values - 1))
    with torch.no_grad():
        policy.action_net.bias[-values:] = torch.as_tensor(np.log(probabilities), dtype=policy.action_net.bias.dtype)


def _team_kwargs(env, config: SelfPlayConfig) -> dict:
    """``team_feature``: where the team flag sits in the observation, for one network per team."""
    if not config.team_networks:
        return {}
    return {"team_feature": env.unwrapped.observation_layout.slice("team").start}


def base_envs(vec) -> list:
    """The hide-and-seek envs inside a vector env (the batched one's arenas, or through SuperSuit's
    layers and our wrappers, unwrapped), so that a schedule can set their curriculum knobs."""
    found, stack = [], [vec]
    seen = set()
    while stack:
        obj = stack.pop()
        if id(obj) in seen or obj is None:
            continue
        seen.add(id(obj))
        if hasattr(obj, "knobs") and hasattr(obj, "state_space") and hasattr(obj, "possible_agents"):
            # The env itself, not a PettingZoo wrapper around it: a wrapper forwards reading an
            # attribute but keeps one set on it to itself, so the knob would never reach the env.
            found.append(getattr(obj, "unwrapped", obj))
            continue
        for name in ("venv", "vec_envs", "envs", "par_env", "env", "vector_env", "unwrapped_env"):
            child = getattr(obj, name, None)
            if isinstance(child, (list, tuple)):
                stack.extend(child)
            elif child is not None:
                stack.append(child)
    return found[::-1]


def hider_pool(vec):
    """The :class:`policies.hide_and_seek.opponent_pool.HiderPool` among ``vec``'s wrappers, or None."""
    from policies.hide_and_seek.opponent_pool import HiderPool

    return _wrapper(vec, HiderPool)


def seeker_pool(vec):
    """The :class:`policies.hide_and_seek.opponent_pool.SeekerPool` among ``vec``'s wrappers, or None."""
    from policies.hide_and_seek.opponent_pool import SeekerPool

    return _wrapper(vec, SeekerPool)


def _wrapper(vec, kind):
    while vec is not None:
        if isinstance(vec, kind):
            return vec
        vec = getattr(vec, "venv", None)
    return None


#: The emergence figures recorded per finished episode: (record key, how to read it from a final info).
EPISODE_FIGURES = {
    "hidden_fraction": lambda info: info["hidden_fraction"],
    "fort": lambda info: float(info["fort"]),
    "chase_share": lambda info: info["chase_share"],
    "box_movement_prep": lambda info: info["box_movement_prep"],
    "locks_hider": lambda info: info["locks_hider"],
    "grabs_hider": lambda info: info["grabs_hider"],
    "grabs_seeker": lambda info: info["grabs_seeker"],
    "locks_seeker": lambda info: info["locks_seeker"],
    "hider_return": lambda info: info["team_return_hider"],
}


def standardise_groups(advantages: np.ndarray, curriculum: np.ndarray, n_agents: int) -> None:
    """In place: ``advantages`` (steps, arenas * n_agents slots) standardised within each group of
    steps (``curriculum`` (steps, arenas): whether the step's arena played the curriculum; every
    slot of an arena shares its arena's group). A group of one value is only centred."""
    groups = np.repeat(np.asarray(curriculum, dtype=bool), n_agents, axis=1)
    for group in (groups, ~groups):
        values = advantages[group]
        if values.size:
            std = values.std()
            advantages[group] = (values - values.mean()) / (std if std > 1e-8 else 1.0)


