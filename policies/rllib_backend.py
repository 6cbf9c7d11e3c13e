"""Shared-policy PPO on Ray RLlib (new API stack): one machine to a cluster.

``marl train ENV --backend rllib`` trains here. The pieces, top to bottom:

- :class:`policies.rllib_env.ArenaMultiAgentEnv`, our own thin RLlib
  ``MultiAgentEnv`` over one of our PettingZoo ``ParallelEnv``\\ s, in the
  installed package so every Ray worker imports the same class by name.
  Unlike RLlib's ``ParallelPettingZooEnv`` it keeps the env's own agent order
  (``possible_agents``, not a set), lets ``agents`` shrink when an episode
  ends, and renders.
- :func:`build_config`: a ``PPOConfig`` with one RLModule (``shared``) that
  every agent maps to (for hide-and-seek the team is an observation
  feature), the same hyper-parameters and network size as the SB3 path
  (:class:`policies.ppo.PPOConfig`), and ``--steps`` counted in agent-steps:
  RLlib's batch sizes count env steps, so a rollout of ``n_steps * n_envs``
  env steps holds ``n_steps * n_envs * n_agents`` agent-steps, as on SB3.
- :class:`RLlibLearner`: the chunked learner ``marl.app.training.train`` drives
  (local Ray bound to 127.0.0.1, or a running cluster by ``address``).
- :class:`RLlibPPO`: the acting :class:`~policies.base.Policy`. It holds the
  trained RLModule only (no Ray cluster needed to act) and saves to one zip
  holding RLlib's own RLModule checkpoint.

Ray is imported only inside this module (in its functions) and by
:mod:`policies.rllib_env`, so the base install never needs it. torch runs one thread in the driver and in
every worker (on two shared cores more threads made an update 20x slower).
"""

from __future__ import annotations

import importlib.util
import logging
import math
import os
import shutil
import socket
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from marl.files import write_atomic
from policies.base import Policy, check_policy_file
from policies.ppo import PPOConfig
from policies.training import tensorboard_writer

ALGO = "rllib-ppo"
MODULE_ID = "shared"
INSTALL_HINT = (
    "--backend rllib needs Ray RLlib, the optional extra 'distributed': "
    "pip install torch==2.13.0 && pip install \"marl-arena[distributed]\" "
    "(in a clone: pip install -e \".[train,distributed]\"); it brings ray[rllib] 2.60 and gymnasium 1.2.2, "
    "so give it a venv of its own"
)
_ZIP_MODULE_DIR = "rl_module"
_SINGLE_NODE_SWITCH = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def require_ray() -> None:
    """A ValueError with the install command when Ray RLlib is not importable."""
    # Looked up, not imported: Ray reads some switches at import (see start_ray).
    spec = importlib.util.find_spec("ray")
    found = spec is not None and any((Path(p) / "rllib").is_dir() for p in (spec.submodule_search_locations or []))
    if not found:
        raise ValueError(INSTALL_HINT)


def _one_thread() -> None:
    import torch

    torch.set_num_threads(1)


# --- the algorithm config ------------------------------------------------------------------------


def _fragment(rollout_env_steps: int, env_runners: int, envs_per_runner: int) -> int:
    """Env steps each env copy samples per iteration: the rollout split over the copies, rounded up."""
    copies = max(1, env_runners) * envs_per_runner
    return max(1, math.ceil(rollout_env_steps / copies))


def _runner_counts(algo_config: dict) -> tuple[int, int]:
    return int(algo_config.get("env_runners", 1)), int(algo_config.get("envs_per_runner", 2))


def build_config(spec, env_runners: int = 1, envs_per_runner: int = 2):
    """The RLlib ``PPOConfig`` of a run: our env, one shared module, SB3's hyper-parameters.

    ``spec.algo_config`` holds :class:`policies.ppo.PPOConfig` fields plus ``env_runners`` and
    ``envs_per_runner``. The rollout is ``n_steps * n_envs`` env steps (SB3's rollout size),
    split over the env runners' env copies; ``batch_size`` is the minibatch in agent samples
    (RLlib counts a module's minibatch in its own samples, i.e. agent-steps here).
    """
    from ray.rllib.algorithms.ppo import PPOConfig as RLlibPPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from policies.rllib_env import ArenaMultiAgentEnv, on_episode_end  # imports Ray: only once it is known installed

    ppo = ppo_config(spec.algo_config)
    env_config = {"env": spec.env, "env_kwargs": {**spec.env_kwargs, **spec.train_overrides}}
    rollout_env_steps = ppo.n_steps * ppo.n_envs
    fragment = _fragment(rollout_env_steps, env_runners, envs_per_runner)
    model = DefaultModelConfig(fcnet_hiddens=list(ppo.net_arch), fcnet_activation=ppo.activation, vf_share_layers=False)
    return (
        RLlibPPOConfig()
        .environment(env=ArenaMultiAgentEnv, env_config=env_config)
        .framework("torch")
        .env_runners(
            num_env_runners=env_runners,
            num_envs_per_env_runner=envs_per_runner,
            num_cpus_per_env_runner=1,
            rollout_fragment_length=fragment,
            gym_env_vectorize_mode="sync",
        )
        # A lost env runner (its node died, its process was ended) is recreated by Ray on a node
        # with a free CPU and taken back by RLlib at the start of an iteration; until then the
        # remaining runners sample the whole rollout (docs/distributed.md, "A node lost mid-run").
        .fault_tolerance(restart_failed_env_runners=True)
        .learners(num_learners=0)
        .multi_agent(
            policies={MODULE_ID},
            policy_mapping_fn=_to_shared_module,
            count_steps_by="env_steps",
        )
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={MODULE_ID: RLModuleSpec(model_config=model)}))
        .training(
            train_batch_size_per_learner=rollout_env_steps,
            # RLlib refuses a minibatch larger than its train batch, which it counts in env steps
            # (SB3's 2,048-sample minibatch against 1,024 env steps of four agents each).
            minibatch_size=min(ppo.batch_size, rollout_env_steps),
            num_epochs=ppo.n_epochs,
            lr=ppo.learning_rate,
            gamma=ppo.gamma,
            lambda_=ppo.gae_lambda,
            clip_param=ppo.clip_range,
            entropy_coeff=ppo.ent_coef,
            vf_loss_coeff=ppo.vf_coef,
            use_kl_loss=False,
            grad_clip=0.5,
            grad_clip_by="global_norm",
        )
        .callbacks(on_episode_end=on_episode_end)
        .debugging(seed=spec.seed, log_level="ERROR")
        .reporting(metrics_num_episodes_for_smoothing=10)
    )


def _to_shared_module(agent_id, episode=None, **kwargs) -> str:
    return MODULE_ID


def ppo_config(algo_config: dict):
    """Our :class:`policies.ppo.PPOConfig` from a run's ``algo_config`` (backend options removed)."""
    return PPOConfig.from_dict({k: v for k, v in algo_config.items() if k not in ("env_runners", "envs_per_runner")})


# --- Ray itself ----------------------------------------------------------------------------------


def start_ray(address: str | None, env_runners: int = 1) -> None:
    """Join the cluster at ``address`` (HOST:PORT), or start a local Ray bound to 127.0.0.1.

    The local Ray gets ``max(cpu_count, env_runners + 1)`` CPUs (one for the driver's learner,
    one per env runner) and no dashboard, and every one of its servers listens on 127.0.0.1
    only: on Linux Ray turns a loopback ``node_ip_address`` into the machine's network address
    unless ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` (Ray's switch for single-node clusters, read
    when ``ray`` is imported), which is set here for the local case unless the user set it.
    Workers get ``OMP_NUM_THREADS=1``; usage stats are off unless the user opted in
    (``RAY_USAGE_STATS_ENABLED=1``). A no-op when Ray is already up.
    """
    if not address:
        os.environ.setdefault(_SINGLE_NODE_SWITCH, "0")
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    if ray.is_initialized():
        return
    logging.getLogger("ray.rllib").setLevel(logging.ERROR)  # RLlib's start-up notices; our bar reports progress
    runtime_env = {"env_vars": {"OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": os.environ["RAY_USAGE_STATS_ENABLED"]}}
    common = {"runtime_env": runtime_env, "log_to_driver": False, "logging_level": logging.ERROR}
    if address:
        _probe(address)
        try:
            ray.init(address=address, **common)
        except Exception as error:  # ConnectionError, AuthenticationError, RuntimeError ...
            raise ValueError(f"--address: cannot join the Ray cluster at {address!r} ({type(error).__name__}: {error})") from None
        return
    from ray._private import ray_constants

    if os.environ[_SINGLE_NODE_SWITCH] == "0":
        # ray may have been imported before the switch was set (RLlibPPO.load, a notebook):
        # its constant is read at call time, and the processes Ray starts inherit the variable.
        ray_constants.ENABLE_RAY_CLUSTER = False
    num_cpus = max(os.cpu_count() or 1, env_runners + 1)
    ray.init(num_cpus=num_cpus, include_dashboard=False, **common)


def _probe(address: str, timeout: float = 5.0) -> None:
    """A clear error at once when nothing listens at HOST:PORT (``ray.init`` would retry for minutes).
    Other address forms (``auto``, ``ray://...``) go to Ray as they are."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit() or "/" in address:
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as error:
        raise ValueError(
            f"--address: cannot join the Ray cluster at {address!r}: nothing answers there ({error}); "
            "start the head first with `ray start --head --port=PORT` (see docs/distributed.md)"
        ) from None


def stop_ray() -> None:
    import ray

    if ray.is_initialized():
        ray.shutdown()


# --- training ------------------------------------------------------------------------------------


class RLlibLearner:
    """The chunked learner of :mod:`marl.app.training` on RLlib: whole PPO iterations per chunk.

    ``agent_steps`` is RLlib's lifetime count of sampled agent-steps. After every chunk the full
    Algorithm checkpoint (module, optimizer, counters) goes to ``checkpoint/rllib/`` for
    ``--resume``; ``policy`` is an :class:`RLlibPPO` over the current module.
    """

    def __init__(self, spec, run, checkpoint: Path | None, address: str | None = None):
        require_ray()
        _one_thread()
        self.spec, self.run = spec, run
        env_runners, envs_per_runner = _runner_counts(spec.algo_config)
        start_ray(address, env_runners)
        config = build_config(spec, env_runners, envs_per_runner)
        self.algo = config.build_algo()
        self._agent_steps = 0
        self.algorithm_checkpoint = run.checkpoint_dir / "rllib"
        if checkpoint is not None:
            interrupted_swap = self.algorithm_checkpoint.with_name(self.algorithm_checkpoint.name + ".old")
            if not self.algorithm_checkpoint.is_dir() and interrupted_swap.is_dir():
                interrupted_swap.rename(self.algorithm_checkpoint)
            if not self.algorithm_checkpoint.is_dir():
                raise ValueError(f"--resume: no RLlib checkpoint in {str(self.algorithm_checkpoint)!r}")
            self.algo.restore_from_path(str(self.algorithm_checkpoint.resolve()))
            self._agent_steps = _lifetime_agent_steps(self.algo.metrics.peek("env_runners", default={}), 0)
        # The acting policy, read back from the latest Algorithm checkpoint (none before the first chunk).
        self.policy = RLlibPPO.from_algorithm_checkpoint(self.algorithm_checkpoint) if checkpoint is not None else None
        self.writer = tensorboard_writer(run.tensorboard / spec.algo)  # the run's Curve writes episode/*

    @staticmethod
    def steps_granularity(spec) -> int:
        """One PPO iteration samples every env copy's fragment: copies x fragment env steps of every
        agent (the rollout, or a little more when it does not split evenly over the copies)."""
        env_runners, envs_per_runner = _runner_counts(spec.algo_config)
        ppo = ppo_config(spec.algo_config)
        copies = max(1, env_runners) * envs_per_runner
        env_steps = copies * _fragment(ppo.n_steps * ppo.n_envs, env_runners, envs_per_runner)
        return env_steps * len(spec.env_fn()().possible_agents)

    @property
    def agent_steps(self) -> int:
        return self._agent_steps

    def train_chunk(self, agent_steps: int, curve, bar) -> None:
        from policies.rllib_env import EPISODES_KEY  # imports Ray

        target = self._agent_steps + agent_steps
        while self._agent_steps < target:
            result = self.algo.train()
            runners = result.get("env_runners", {})
            steps = _lifetime_agent_steps(runners, self._agent_steps)
            for record in runners.get(EPISODES_KEY, []) or []:
                curve.add(steps, record["episode_return"], record["final_infos"])
            bar.update(steps - self._agent_steps)
            self._agent_steps = steps
            if self.writer is not None:
                stats = result.get("learners", {}).get(MODULE_ID, {})
                for key in ("policy_loss", "vf_loss", "entropy", "total_loss", "vf_explained_var"):
                    if isinstance(stats.get(key), (int, float)):
                        self.writer(f"train/{key}", float(stats[key]), steps)
            bar.set_postfix(curve.postfix())
        self._save_algorithm()
        self.policy = RLlibPPO.from_algorithm_checkpoint(self.algorithm_checkpoint)

    def _save_algorithm(self) -> None:
        """RLlib's checkpoint folder, written next to the old one and swapped in by renames, so an
        interrupted save leaves the previous checkpoint whole."""
        final = self.algorithm_checkpoint
        partial, old = final.with_name(final.name + ".partial"), final.with_name(final.name + ".old")
        final.parent.mkdir(parents=True, exist_ok=True)
        for leftover in (partial, old):
            shutil.rmtree(leftover, ignore_errors=True)
        self.algo.save_to_path(str(partial.resolve()))
        if final.exists():
            final.rename(old)
        partial.rename(final)
        shutil.rmtree(old, ignore_errors=True)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        self.algo.stop()
        stop_ray()


def _lifetime_agent_steps(runner_metrics: dict, default: int) -> int:
    """All agents' sampled steps so far (RLlib reports them per agent)."""
    per_agent = runner_metrics.get("num_agent_steps_sampled_lifetime")
    if not per_agent:
        return default
    return int(round(sum(float(v) for v in per_agent.values())))


# --- acting ---------------------------------------------------------------------------------------


class RLlibPPO(Policy):
    """The trained shared RLModule acting for every agent (no Ray cluster needed).

    ``save`` writes one zip holding RLlib's RLModule checkpoint (its weights, class and
    spaces); ``load`` reads it back with ``RLModule.from_checkpoint``.
    """

    algo = ALGO

    def __init__(self, module, module_dir: Path | None = None):
        self.module = module
        self._module_dir = module_dir

    @classmethod
    def from_algorithm_checkpoint(cls, folder: Path) -> "RLlibPPO":
        module_dir = Path(folder) / "learner_group" / "learner" / "rl_module" / MODULE_ID
        return cls(_load_module(module_dir), module_dir)

    def act(self, observations: dict[str, Any], deterministic: bool = True) -> dict[str, Any]:
        import torch
        from ray.rllib.core.columns import Columns

        names = list(observations)
        if not names:
            return {}
        batch = torch.as_tensor(np.stack([np.asarray(observations[a], dtype=np.float32) for a in names]))
        with torch.no_grad():
            if deterministic:
                out = self.module.forward_inference({Columns.OBS: batch})
                dist_cls = self.module.get_inference_action_dist_cls()
            else:
                out = self.module.forward_exploration({Columns.OBS: batch})
                dist_cls = self.module.get_exploration_action_dist_cls()
            dist = dist_cls.from_logits(out[Columns.ACTION_DIST_INPUTS])
            if deterministic:
                dist = dist.to_deterministic()
            actions = dist.sample().cpu().numpy()
        return {a: (int(x) if np.ndim(x) == 0 else np.asarray(x, dtype=np.int64)) for a, x in zip(names, actions)}

    def save(self, path: str | os.PathLike) -> Path:
        """A zip of the RLModule checkpoint folder, written atomically."""
        path = Path(path)
        with tempfile.TemporaryDirectory(prefix="rllib-module-") as tmp:
            source = Path(tmp) / _ZIP_MODULE_DIR
            self.module.save_to_path(str(source))

            def write(target: Path) -> None:
                with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
                    archive.writestr("marl_policy.txt", f"{ALGO}\n")
                    for file in sorted(source.rglob("*")):
                        if file.is_file():
                            archive.write(file, file.relative_to(source.parent).as_posix())

            return write_atomic(path, write)

    @classmethod
    def load(cls, path: str | os.PathLike, **kwargs) -> "RLlibPPO":
        path = check_policy_file(path, "policy")
        try:
            require_ray()
        except ValueError as error:
            raise ValueError(f"policy: {str(path)!r} was trained with --backend rllib; {error}") from None
        _one_thread()
        with tempfile.TemporaryDirectory(prefix="rllib-module-") as tmp:
            try:
                with zipfile.ZipFile(path) as archive:
                    if "marl_policy.txt" not in archive.namelist():
                        raise ValueError("no marl_policy.txt in the zip")
                    archive.extractall(tmp)
                module = _load_module(Path(tmp) / _ZIP_MODULE_DIR)
            except Exception as error:  # a damaged zip or module checkpoint raises many kinds
                raise ValueError(f"policy: {str(path)!r} is not a readable RLlib policy ({type(error).__name__}: {error})") from None
        return cls(module)


def _load_module(folder: Path):
    from ray.rllib.core.rl_module.rl_module import RLModule

    module = RLModule.from_checkpoint(str(Path(folder).resolve()))
    module.eval()
    return module
