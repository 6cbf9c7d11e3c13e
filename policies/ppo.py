"""Shared-policy PPO: one stable-baselines3 network plays every agent (parameter sharing).

SB3's PPO sees ``n_envs * n_agents`` parallel single-agent envs (one slot per
agent of each of ``n_envs`` arenas) whose experience all trains the same
network. Envs with a batched vector env (``warehouse_v0.vector_env``,
:class:`envs.vector.ArenaVectorEnv`) are stepped through it
(:class:`policies.sb3_vec_env.SB3VectorEnv`): arrays in and out, one forward
pass for every slot. Any other PettingZoo ``ParallelEnv`` goes through
SuperSuit, which gives the same slots: one per agent
(``pettingzoo_env_to_vec_env_v1``), copies stacked (``concat_vec_envs_v1``). Every agent
of our envs has the same spaces, and role or team is an observation feature,
so nothing needs padding. ``agent_steps`` counts one step of one agent, which
is exactly what SB3's ``num_timesteps`` counts here.

torch is set to one thread: on two shared cores two threads made updates
many times slower.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from gymnasium import spaces

from marl.files import write_atomic
from marl.validation import check_integer_at_least, check_number, is_number
from policies.base import Policy, check_policy_file
from policies.players import old_module_paths


#: The hidden layers' activations a config may name, by the name of their torch module.
ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU"}


def activation_module(name: str):
    """The torch module class of an activation named in :data:`ACTIVATIONS`."""
    import torch

    return getattr(torch.nn, ACTIVATIONS[name])


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters (SB3 names), sized for a 2-core CPU.

    n_envs: arenas (copies of the env) stepped together, each one slot per agent.
    n_steps: env steps per arena per rollout; the rollout holds n_steps * n_envs * n_agents samples
        (4,096 for four robots, in 32 arenas of 32 steps, so one forward pass serves 128 slots:
        the network's per-call cost is shared by twice the slots of 16 arenas of 64 steps).
    batch_size: minibatch size; n_epochs: passes over each rollout. Minibatches of 2,048 (two per
        rollout) with a learning rate of 1e-3 cost a quarter of the updates of 512 at 3e-4 and
        trained the main job as well (93% of the upper reference at 500k agent-steps against 92%;
        one seed each, docs/experiments/2026-12-speed.md).
    learning_rate, gamma, gae_lambda, clip_range, ent_coef, vf_coef: as in SB3's PPO.
    net_arch: hidden layer sizes of the policy and value networks.
    activation: the hidden layers' activation, ``"tanh"`` (SB3's default for PPO) or ``"relu"``.

    The network and the arenas were chosen by measurement (docs/benchmarks.md, "Training speed"):
    ReLU 48-48 on 32 arenas x 32 steps trains the main job 1.7x faster per CPU-second than
    SB3's tanh 64-64 on 16 x 64 (interleaved in one process) and reached 93.5%, 93.1% and 92.5%
    of the upper reference at 500k agent-steps on seeds 0-2 (tanh 64-64: 93.0%, 93.5%). Three
    epochs instead of five were faster still but left the policy standing still (0 deliveries).
    """

    n_envs: int = 32
    n_steps: int = 32
    batch_size: int = 2048
    n_epochs: int = 5
    learning_rate: float = 1e-3
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    net_arch: tuple[int, ...] = (48, 48)
    activation: str = "relu"

    def __post_init__(self) -> None:
        for name in ("n_envs", "n_steps", "batch_size", "n_epochs"):
            check_integer_at_least(name, getattr(self, name), 1)
        for name, low, high in (("learning_rate", 1e-12, 10.0), ("gamma", 0.0, 1.0), ("gae_lambda", 0.0, 1.0),
                                ("clip_range", 1e-6, 10.0), ("ent_coef", 0.0, 10.0), ("vf_coef", 0.0, 100.0)):  # fmt: skip
            check_number(name, getattr(self, name), low, high)
        if not self.net_arch or not all(is_number(n, integer=True) and n >= 1 for n in self.net_arch):
            raise ValueError(f"net_arch: must be one or more positive layer sizes, got {self.net_arch!r}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation: must be one of {sorted(ACTIVATIONS)}, got {self.activation!r}")

    @classmethod
    def from_dict(cls, fields: dict) -> "PPOConfig":
        """From a run's ``algo_config`` (JSON: ``net_arch`` comes back as a list)."""
        fields = dict(fields)
        if "net_arch" in fields:
            fields["net_arch"] = tuple(fields["net_arch"])
        return cls(**fields)


def _FinalInfosKept(env):
    """The env with empty reset infos, so a finished episode's final infos survive SuperSuit.

    SuperSuit's auto-reset merges the new episode's reset infos over the final
    step's infos (``{**final, **reset}``); an env whose reset infos share keys
    with its step infos (hide-and-seek's hidden fraction, say) would report the
    fresh episode's zeros as the finished episode's totals.
    """
    from pettingzoo.utils.wrappers import BaseParallelWrapper

    class FinalInfosKept(BaseParallelWrapper):
        def reset(self, seed=None, options=None):
            observations, _ = self.env.reset(seed=seed, options=options)
            return observations, {agent: {} for agent in self.env.agents}

    return FinalInfosKept(env)


def make_vec_env(env_fn, n_envs: int, seed: int, vector_env_fn=None, workers: int = 1):
    """SB3 vector env over ``n_envs`` arenas, one slot per agent, seeded at its first reset.

    Through the env's batched ``vector_env_fn(num_envs)`` when given (spread over ``workers``
    processes when more than one), else SuperSuit over copies of the PettingZoo ``env_fn()``.
    """
    from stable_baselines3.common.vec_env import VecMonitor  # SB3 is the optional extra 'train'

    if vector_env_fn is None and workers > 1:
        raise ValueError("workers: more than one worker needs an env with a batched vector env (vector_env)")
    if vector_env_fn is not None:
        from policies.sb3_vec_env import SB3VectorEnv, SubprocSB3VectorEnv  # imports SB3

        if workers > 1:
            vec = SubprocSB3VectorEnv(vector_env_fn, n_envs, workers)
        else:
            vec = SB3VectorEnv(vector_env_fn(n_envs))
        vec.seed(seed)
        return VecMonitor(vec)
    import supersuit as ss
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class SeededSB3VecEnv(SB3VecEnvWrapper):
        """SuperSuit's SB3 wrapper, able to take SB3's ``seed()`` call.

        ``ConcatVecEnv`` has no ``seed()`` (SB3 calls it when PPO gets a seed), and the
        wrapper's ``reset()`` drops the seed; this keeps it for the next reset, where
        ``ConcatVecEnv`` seeds copy ``i`` with ``seed + i``.
        """

        def __init__(self, concat):
            super().__init__(concat.venv)
            self._pending_seed = None

        def seed(self, seed=None):
            self._pending_seed = seed
            return [seed] * self.num_envs

        def get_attr(self, attr_name, indices=None):
            # SuperSuit's vector env cannot answer get_attr("render_mode"), which SB3's
            # wrappers ask for at construction; the value is known here.
            if attr_name == "render_mode":
                return [self.render_mode] * self.num_envs
            return super().get_attr(attr_name, indices)

        def reset(self, seed=None, options=None):
            seed = self._pending_seed if seed is None else seed
            self._pending_seed = None
            observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
            return observations

    vec = ss.pettingzoo_env_to_vec_env_v1(_FinalInfosKept(env_fn()))
    vec = ss.concat_vec_envs_v1(vec, n_envs, num_cpus=0, base_class="stable_baselines3")
    vec = SeededSB3VecEnv(vec)
    vec.seed(seed)
    return VecMonitor(vec)


class SharedPPO(Policy):
    """SB3 PPO with one network for all agents; ``act`` batches every agent's observation."""

    algo = "ppo"

    def __init__(self, model):
        self.model = model

    @classmethod
    def create(cls, env_fn, config: PPOConfig | None = None, seed: int = 0, tensorboard_log: str | None = None,
               vector_env_fn=None, workers: int = 1) -> "SharedPPO":  # fmt: skip
        """A new PPO on ``n_envs`` arenas: ``vector_env_fn(num_envs)`` (a batched env, in ``workers``
        processes) or copies of ``env_fn()``."""
        import torch
        from stable_baselines3 import PPO

        torch.set_num_threads(1)
        config = config or PPOConfig()
        vec = make_vec_env(env_fn, config.n_envs, seed, vector_env_fn, workers)
        params = asdict(config)
        params.pop("n_envs")
        net_arch = list(params.pop("net_arch"))
        activation = activation_module(params.pop("activation"))
        from policies.lean_policy import LeanActorCriticPolicy

        model = PPO(
            LeanActorCriticPolicy,
            vec,
            seed=seed,
            policy_kwargs={"net_arch": net_arch, "activation_fn": activation},
            tensorboard_log=tensorboard_log,
            verbose=0,
            device="cpu",
            **params,
        )
        return cls(model)

    @property
    def agent_steps(self) -> int:
        return int(self.model.num_timesteps)

    def learn(self, agent_steps: int, callback=None, tb_log_name: str = "ppo"):
        """Train for ``agent_steps`` more agent-steps (rounded up to whole rollouts by SB3)."""
        import torch

        torch.set_num_threads(1)
        self.model.learn(agent_steps, callback=callback, reset_num_timesteps=False, tb_log_name=tb_log_name)
        return self

    def act(self, observations, deterministic: bool = True):
        names = list(observations)
        if not names:
            return {}
        batch = np.stack([observations[a] for a in names])
        size = getattr(self.model.policy, "actor_input_size", None)
        if size is not None and batch.shape[1] == size:
            # An asymmetric actor-critic (policies.hide_and_seek.selfplay): the actor reads only the
            # observation, so the state inputs the critic trained on are padded with zeros.
            batch = np.pad(batch, ((0, 0), (0, self.model.observation_space.shape[0] - size)))
        actions, _ = self.model.predict(batch, deterministic=deterministic)
        return {a: (int(x) if np.ndim(x) == 0 else np.asarray(x)) for a, x in zip(names, actions)}

    def mismatch(self, env) -> str | None:
        agent = env.possible_agents[0]
        observation_space = self.model.observation_space
        actor_size = getattr(self.model.policy, "actor_input_size", None)
        if actor_size is not None:  # an asymmetric actor-critic: it acts on the observation, its critic read state() too
            state_size = observation_space.shape[0] - actor_size
            env_state = getattr(getattr(env, "unwrapped", env), "state_space", None)
            if env_state is None or env_state.shape != (state_size,):
                return f"the policy's critic read a state of {state_size} numbers, the env's state is {env_state}"
            observation_space = spaces.Box(observation_space.low[:actor_size], observation_space.high[:actor_size],
                                           dtype=observation_space.dtype)  # fmt: skip
        for what, mine, theirs in (("observation", observation_space, env.observation_space(agent)),
                                   ("action", self.model.action_space, env.action_space(agent))):
            if getattr(mine, "shape", None) != getattr(theirs, "shape", None) or type(mine) is not type(theirs) \
                    or getattr(mine, "n", None) != getattr(theirs, "n", None):
                return f"the policy's {what} space is {mine}, the env's {theirs}"
        return None

    def save(self, path: str | os.PathLike) -> Path:
        """SB3's zip, written to a temporary file and renamed (SB3 itself writes in place)."""
        path = Path(path)

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as file:  # an open file: SB3 writes it as given (a name it may extend with ".zip")
                self.model.save(file)

        return write_atomic(path, write)

    @classmethod
    def load(cls, path: str | os.PathLike, env_fn=None, config: PPOConfig | None = None, seed: int = 0,
             vector_env_fn=None, workers: int = 1, **kwargs) -> "SharedPPO":  # fmt: skip
        """Load a saved model; pass ``env_fn`` (and ``vector_env_fn``) to continue training it (acting needs no env)."""
        import torch
        from stable_baselines3 import PPO

        torch.set_num_threads(1)
        path = check_policy_file(path, "policy")
        env = make_vec_env(env_fn, (config or PPOConfig()).n_envs, seed, vector_env_fn, workers) if env_fn is not None else None
        try:
            with old_module_paths():  # a model saved before its classes' modules moved
                model = PPO.load(path, env=env, device="cpu", **kwargs)
        except Exception as error:  # SB3 raises many kinds for a damaged zip
            raise ValueError(f"policy: {str(path)!r} is not a readable PPO model ({type(error).__name__}: {error})") from None
        loaded = cls(model)
        if env is not None:  # SB3's load reseeds everything with the seed saved in the file: ``seed`` is meant
            loaded.reseed(seed)
        return loaded

    def reseed(self, seed: int) -> "SharedPPO":
        """Seed the training from here on: torch's and numpy's generators (the actions sampled) and the
        env's next reset (copy ``i`` gets ``seed + i``)."""
        self.model.seed = seed
        self.model.set_random_seed(seed)
        return self


class PPOLearner:
    """The :class:`~policies.base.Learner` of shared PPO: SB3's ``learn`` per chunk, a callback for the curve."""

    def __init__(self, spec, run, checkpoint: Path | None, workers: int = 1):
        config = PPOConfig.from_dict(spec.algo_config)
        env_fn, vector_env_fn = spec.env_fn(train=True), spec.vector_env_fn()
        if checkpoint is not None:
            self.policy = SharedPPO.load(checkpoint, env_fn=env_fn, config=config, seed=spec.seed, vector_env_fn=vector_env_fn,
                                         workers=workers)  # fmt: skip
            # A resumed run is seeded from the seed and the steps done (as IQL's): reproducible, and not
            # the first chunk's episodes and sampling noise again.
            self.policy.reseed(spec.seed + self.policy.agent_steps)
            self.policy.model.tensorboard_log = str(run.tensorboard)
        else:
            self.policy = SharedPPO.create(env_fn, config, seed=spec.seed, tensorboard_log=str(run.tensorboard),
                                           vector_env_fn=vector_env_fn, workers=workers)  # fmt: skip
        self.n_agents = len(env_fn().possible_agents)
        self.writer = None  # SB3 writes its own TensorBoard files (episode/* through the callback)

    @staticmethod
    def steps_granularity(spec) -> int:
        """SB3 trains whole rollouts: n_steps x n_envs x agents agent-steps each."""
        config = PPOConfig.from_dict(spec.algo_config)
        return config.n_steps * config.n_envs * len(spec.env_fn()().possible_agents)

    @property
    def agent_steps(self) -> int:
        return self.policy.agent_steps

    def train_chunk(self, agent_steps: int, curve, bar) -> None:
        callback = progress_callback(self.n_agents, curve, bar, on_rollout_start=self._rollout_starts)
        self.policy.learn(agent_steps, callback=callback, tb_log_name="ppo")
        # The whole chunk is learned from: a Ctrl-C noticed only after it (between chunks) keeps every step.
        self._trained_through = self.policy.agent_steps

    def _rollout_starts(self, agent_steps: int) -> None:
        self._trained_through = agent_steps  # every rollout before this one has been trained on

    def on_interrupt(self) -> None:
        """Ctrl-C mid-rollout: count only the agent-steps the weights have learned from, so the
        checkpoint resumes on whole rollouts (the unfinished rollout's steps are collected again)."""
        self.policy.model.num_timesteps = getattr(self, "_trained_through", self.policy.agent_steps)

    def close(self) -> None:
        self.policy.model.get_env().close()  # ends the worker processes, if any


def progress_callback(n_agents: int, curve, bar, on_rollout_start=None):
    """An SB3 callback feeding the progress bar, the curve (one record per finished env copy) and TensorBoard;
    ``on_rollout_start(agent_steps)`` hears of every rollout begun."""
    from stable_baselines3.common.callbacks import BaseCallback  # SB3 is the optional extra 'train'

    class Progress(BaseCallback):
        def _on_rollout_start(self) -> None:
            if on_rollout_start is not None:
                on_rollout_start(self.num_timesteps)

        def _on_step(self) -> bool:
            bar.update(self.training_env.num_envs)
            dones, infos = self.locals["dones"], self.locals["infos"]
            for start in range(0, len(dones), n_agents):
                if dones[start]:
                    slots = infos[start : start + n_agents]
                    ret = float(np.mean([s["episode"]["r"] for s in slots if "episode" in s]))
                    curve.add(self.num_timesteps, ret, dict(enumerate(slots)))
                    for key, value in curve.records[-1].items():
                        if key != "agent_steps":
                            self.logger.record_mean(f"episode/{key}", value)
                    bar.set_postfix(curve.postfix())
            return True

    return Progress()
