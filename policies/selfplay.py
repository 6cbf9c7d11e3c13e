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
- :func:`selfplay_model` builds SB3's PPO on the SuperSuit vector env with the horizon-sized
  discount and batches of :class:`SelfPlayConfig`;
- :class:`Schedules` (an SB3 callback) anneals the entropy bonus and the curriculum's
  ``box_at_door_probability`` and records every finished episode's emergence figures
  (hidden fraction, fort, chase share, box movement in preparation, grabs and locks per
  team, the hiders' return) into a :class:`policies.training.Curve` and TensorBoard.

``SelfPlayConfig(team_networks=True)`` gives each team its own hidden layers inside the
same model (:mod:`policies.team_networks`), instead of one network with the team as a feature.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces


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
    from stable_baselines3.common.policies import ActorCriticPolicy

    class StateCriticPolicy(ActorCriticPolicy):
        """Actor on the first ``actor_size`` inputs, critic on all of them (see the module docstring)."""

        def __init__(self, *args, actor_size: int, team_feature: int | None = None, **kwargs):
            self.actor_input_size = int(actor_size)
            self.team_feature = team_feature
            kwargs["share_features_extractor"] = False
            super().__init__(*args, **kwargs)

        def _build_mlp_extractor(self) -> None:
            if self.team_feature is None:
                return super()._build_mlp_extractor()
            from policies.team_networks import team_split_mlp_class

            self.mlp_extractor = team_split_mlp_class()(
                self.features_dim, self.net_arch, self.activation_fn, self.device, self.team_feature
            )

        def make_features_extractor(self):
            # The first call builds the actor's extractor, the second the critic's.
            if not hasattr(self, "_built_actor_extractor"):
                self._built_actor_extractor = True
                return _masked_flatten_class()(self.observation_space, self.actor_input_size)
            return super().make_features_extractor()

    return StateCriticPolicy


StateCriticPolicy = _state_critic_policy_class()


@dataclass(frozen=True)
class SelfPlayConfig:
    """PPO hyper-parameters for hide_and_seek_v1's 80-step episodes on a 2-core CPU.

    n_envs: env copies (each gives one slot per agent); n_steps: env steps per copy per
    rollout (two episodes); batch_size, n_epochs: minibatch and passes per rollout;
    gamma 0.98 (a 50-step horizon: the 48 steps of play) and gae_lambda 0.95;
    learning rate annealed linearly from ``learning_rate`` to ``final_learning_rate``;
    entropy bonus from ``ent_coef`` to ``final_ent_coef``; the curriculum's knobs, the
    door probability (``door_probability`` -> ``final_door_probability``) and the chance
    that the hiders start in their room (``room_probability`` -> ``final_room_probability``),
    annealed linearly over the first ``curriculum_share`` of training, so the last part
    trains on the default game the evaluation plays; net_arch: hidden layers of actor and
    critic; team_networks: one set of those layers per team (:mod:`policies.team_networks`)
    instead of one shared set with the team as an input. The curriculum starts with both
    knobs at 1 (hiders inside, planks across the door: only "lock it" is left to find)
    because the first run, from 0.6 and hiders anywhere, never locked a fort
    (docs/benchmarks.md).
    """

    n_envs: int = 4
    n_steps: int = 160
    batch_size: int = 640
    n_epochs: int = 4
    gamma: float = 0.98
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    learning_rate: float = 3e-4
    final_learning_rate: float = 1e-4
    ent_coef: float = 0.02
    final_ent_coef: float = 0.005
    door_probability: float = 1.0
    final_door_probability: float = 0.0
    room_probability: float = 1.0
    final_room_probability: float = 0.0
    curriculum_share: float = 0.6
    net_arch: tuple[int, ...] = (128, 128)
    team_networks: bool = False


def _linear(start: float, end: float, progress_done: float) -> float:
    return start + (end - start) * min(1.0, max(0.0, progress_done))


def selfplay_model(env_fn, config: SelfPlayConfig, seed: int = 0, tensorboard_log: str | None = None):
    """SB3 PPO over the wrapped env with :class:`StateCriticPolicy`; returns (model, vec_env)."""
    import torch
    from stable_baselines3 import PPO

    from policies.ppo import make_vec_env

    torch.set_num_threads(1)
    probe = StateObservations(env_fn())
    vec = make_vec_env(lambda: StateObservations(env_fn()), config.n_envs, seed)
    start, end = config.learning_rate, config.final_learning_rate
    model = PPO(
        StateCriticPolicy,
        vec,
        learning_rate=lambda remaining: end + (start - end) * remaining,
        n_steps=config.n_steps,
        batch_size=config.batch_size,
        n_epochs=config.n_epochs,
        gamma=config.gamma,
        gae_lambda=config.gae_lambda,
        clip_range=config.clip_range,
        ent_coef=config.ent_coef,
        policy_kwargs={"actor_size": probe.actor_size, "net_arch": list(config.net_arch), **_team_kwargs(probe, config)},
        tensorboard_log=tensorboard_log,
        seed=seed,
        device="cpu",
        verbose=0,
    )
    return model, vec


def _team_kwargs(env, config: SelfPlayConfig) -> dict:
    """``team_feature``: where the team flag sits in the observation, for one network per team."""
    if not config.team_networks:
        return {}
    return {"team_feature": env.unwrapped.observation_layout.slice("team").start}


def base_envs(vec) -> list:
    """The hide-and-seek envs inside a :func:`policies.ppo.make_vec_env` vector env (through
    SuperSuit's layers and our wrappers, unwrapped), so that a schedule can set their curriculum knobs."""
    found, stack = [], [vec]
    seen = set()
    while stack:
        obj = stack.pop()
        if id(obj) in seen or obj is None:
            continue
        seen.add(id(obj))
        if hasattr(obj, "box_at_door_probability") and hasattr(obj, "state_space"):
            # The env itself: a wrapper forwards reads of the knob but keeps a write for itself.
            found.append(getattr(obj, "unwrapped", obj))
            continue
        for name in ("venv", "vec_envs", "envs", "par_env", "env", "vector_env", "unwrapped_env"):
            child = getattr(obj, name, None)
            if isinstance(child, (list, tuple)):
                stack.extend(child)
            elif child is not None:
                stack.append(child)
    return found


#: The emergence figures recorded per finished episode: (record key, how to read it from a final info).
EPISODE_FIGURES = {
    "hidden_fraction": lambda info: info["hidden_fraction"],
    "fort": lambda info: float(info["fort"]),
    "chase_share": lambda info: info["chase_share"],
    "box_movement_prep": lambda info: info["box_movement_prep"],
    "locks_hider": lambda info: info["locks"]["hider"],
    "grabs_hider": lambda info: info["grabs"]["hider"],
    "grabs_seeker": lambda info: info["grabs"]["seeker"],
    "locks_seeker": lambda info: info["locks"]["seeker"],
    "hider_return": lambda info: info["team_return"]["hider"],
}


def schedules(config: SelfPlayConfig, total_steps: int, records: list, bar=None, vec_envs=()):
    """The SB3 callback of the recipe (see the module docstring); ``records`` collects one dict per episode."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Schedules(BaseCallback):
        def _on_rollout_start(self) -> None:
            done = self.num_timesteps / max(1, total_steps)
            self.model.ent_coef = _linear(config.ent_coef, config.final_ent_coef, done)
            share = done / max(config.curriculum_share, 1e-9)
            self._knobs = {
                "box_at_door_probability": _linear(config.door_probability, config.final_door_probability, share),
                "hider_room_probability": _linear(config.room_probability, config.final_room_probability, share),
            }
            for env in vec_envs:
                for knob, value in self._knobs.items():
                    setattr(env, knob, value)
            self.logger.record("schedule/ent_coef", self.model.ent_coef)
            for knob, value in self._knobs.items():
                self.logger.record(f"schedule/{knob}", value)

        def _on_step(self) -> bool:
            if bar is not None:
                bar.update(self.training_env.num_envs)
            dones, infos = self.locals["dones"], self.locals["infos"]
            n_agents = self._agents()
            for start in range(0, len(dones), n_agents):
                if dones[start]:
                    info = infos[start]
                    record = {"agent_steps": int(self.num_timesteps), **self._knobs}
                    record.update({key: float(read(info)) for key, read in EPISODE_FIGURES.items()})
                    records.append(record)
                    for key, value in record.items():
                        if key != "agent_steps":
                            self.logger.record_mean(f"episode/{key}", value)
                    if bar is not None:
                        recent = records[-20:]
                        bar.set_postfix({k: f"{np.mean([r[k] for r in recent]):.2f}" for k in ("hider_return", "hidden_fraction", "fort")})
            return True

        def _agents(self) -> int:
            if not hasattr(self, "_n_agents"):
                self._n_agents = len(vec_envs[0].possible_agents) if vec_envs else 1
            return self._n_agents

    return Schedules()
