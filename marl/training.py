"""A training run, top to bottom: learner, chunks with checkpoints, evaluation, pictures.

``train(spec, folder)`` is what ``marl train`` does:

1. write ``run.json`` (or, with ``resume``, read it and the latest checkpoint);
2. train in chunks of ``checkpoint_every`` agent-steps, with a progress bar
   showing the live return and the env's headline figure (deliveries per
   episode, hidden fraction), TensorBoard scalars, and an atomic checkpoint
   (policy + curve so far) after every chunk;
3. save the final policy, evaluate it against the random policy (and, for
   the warehouse, the upper reference), and write ``metrics.json``,
   ``learning_curve.png``, ``evaluation.md`` and ``episode.gif``.

An interrupted run loses at most one chunk: ``resume=True`` continues from
the last checkpoint to the same (or a new) ``steps`` target.
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from functools import partial
from pathlib import Path

import numpy as np
from tqdm import tqdm

from envs import registry
from marl import evaluate as ev
from marl import plots
from marl import render as rendering
from marl.files import write_json, write_text
from marl.validation import check_integer_at_least
from marl.runs import RunDir

ALGOS = ("ppo", "iql", "rllib-ppo")  # rllib-ppo: `marl train --backend rllib` (policies.rllib_backend)


@dataclass
class TrainSpec:
    """What to train (everything ``run.json`` records).

    env: registry name (``warehouse``, ``hide_and_seek``).
    env_kwargs: the env as evaluated (``parallel_env`` keywords).
    train_overrides: extra keywords for the training env only (e.g. reward shaping).
    algo: ``ppo`` or ``iql`` (SB3 / our own), or ``rllib-ppo`` (Ray RLlib); algo_config: its
    hyper-parameters (PPOConfig / IQLConfig fields; rllib-ppo adds ``env_runners``, ``envs_per_runner``).
    steps: total agent-steps; checkpoint_every: agent-steps per chunk.
    eval_episodes: episodes per evaluated policy; gif_steps: env steps in the GIF.
    """

    env: str
    env_kwargs: dict
    algo: str
    seed: int = 0
    steps: int = 200_000
    train_overrides: dict = field(default_factory=dict)
    algo_config: dict = field(default_factory=dict)
    checkpoint_every: int = 0
    eval_episodes: int = 5
    gif_steps: int = 200

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"--algo: must be one of {list(ALGOS)}, got {self.algo!r}")
        registry.get(self.env)
        for name, value, low in (
            ("--steps", self.steps, 1),
            ("--seed", self.seed, 0),
            ("--checkpoint-every", self.checkpoint_every, 0),
            ("--eval-episodes", self.eval_episodes, 1),
            ("--gif-steps", self.gif_steps, 0),
        ):
            check_integer_at_least(name, value, low)

    @property
    def chunk(self) -> int:
        """Agent-steps between checkpoints: ``checkpoint_every``, or a tenth of the budget when 0."""
        return self.checkpoint_every or max(1, self.steps // 10)

    @classmethod
    def from_run(cls, run: RunDir) -> "TrainSpec":
        """The spec a run folder's run.json records; a clear error if it is damaged."""
        data = run.read_run()
        try:
            return cls(**data["spec"])
        except (KeyError, TypeError) as error:
            raise ValueError(f"run: {str(run.run_json)!r} does not hold a valid run spec ({error})") from None

    def env_fn(self, train: bool = False, **extra):
        module = registry.get(self.env).load()
        kwargs = {**self.env_kwargs, **(self.train_overrides if train else {}), **extra}
        return partial(module.parallel_env, **kwargs)


# --- learners behind one chunked interface ----------------------------------------------------


#: Per env: the headline figure of an episode (curve key, axis label) and how to read it
#: from the agents' final infos.
HEADLINES = {
    "warehouse": ("deliveries", "deliveries / episode", lambda infos: float(sum(i["deliveries"] for i in infos))),
    "hide_and_seek": ("hidden_fraction", "hidden fraction", lambda infos: float(infos[0]["hidden_fraction"])),
}


def _episode_figures(env_name: str, final_infos: dict) -> dict:
    """The headline figure of one finished episode, from its agents' final infos."""
    key, _, read = HEADLINES[env_name]
    return {key: read(list(final_infos.values()))}


class _Curve:
    """Episode records as training goes: agent-steps, mean return per agent, the env's figure."""

    def __init__(self, env_name: str, records: list[dict] | None = None, writer=None):
        self.env_name, self.records, self.writer = env_name, list(records or []), writer

    def add(self, agent_steps: int, episode_return: float, final_infos: dict) -> None:
        record = {"agent_steps": int(agent_steps), "episode_return": float(episode_return)}
        record.update(_episode_figures(self.env_name, final_infos))
        self.records.append(record)
        if self.writer is not None:
            for key, value in record.items():
                if key != "agent_steps":
                    self.writer(f"episode/{key}", value, agent_steps)

    def postfix(self) -> dict:
        recent = self.records[-10:]
        if not recent:
            return {}
        out = {"return": f"{np.mean([r['episode_return'] for r in recent]):.2f}"}
        key = HEADLINES[self.env_name][0]
        out[key] = f"{np.mean([r[key] for r in recent]):.2f}"
        return out


class IQLLearner:
    def __init__(self, spec: TrainSpec, run: RunDir, checkpoint: Path | None):
        from policies.iql import IndependentQ, IQLConfig

        self.env = spec.env_fn(train=True)()
        if checkpoint is not None:
            self.policy = IndependentQ.load(checkpoint)
        else:
            self.policy = IndependentQ.for_env(self.env, IQLConfig(**spec.algo_config), seed=spec.seed)
        # A resumed run reseeds its env from the seed and the steps done, so it is reproducible too.
        self._seed = spec.seed if checkpoint is None else spec.seed + self.policy.steps
        self.writer = _tensorboard_writer(run.tensorboard)

    @property
    def agent_steps(self) -> int:
        return self.policy.steps

    def train_chunk(self, agent_steps: int, curve: _Curve, bar: tqdm) -> None:
        def on_episode(record):
            curve.add(record["agent_steps"], record["episode_return"], record["final_infos"])
            bar.set_postfix(curve.postfix())

        target = self.policy.steps + agent_steps
        while self.policy.steps < target:  # small pieces, so the bar moves smoothly
            before = self.policy.steps
            piece = min(2_000, target - self.policy.steps)
            self.policy.learn(self.env, piece, seed=self._seed, progress=False, on_episode=on_episode)
            self._seed = None
            bar.update(self.policy.steps - before)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


class PPOLearner:
    def __init__(self, spec: TrainSpec, run: RunDir, checkpoint: Path | None):
        from policies.ppo import PPOConfig, SharedPPO

        config = PPOConfig(**_ppo_config_fields(spec.algo_config))
        env_fn = spec.env_fn(train=True)
        if checkpoint is not None:
            self.policy = SharedPPO.load(checkpoint, env_fn=env_fn, config=config, seed=spec.seed)
            self.policy.model.tensorboard_log = str(run.tensorboard)
        else:
            self.policy = SharedPPO.create(env_fn, config, seed=spec.seed, tensorboard_log=str(run.tensorboard))
        self.n_agents = len(env_fn().possible_agents)

    @property
    def agent_steps(self) -> int:
        return self.policy.agent_steps

    def train_chunk(self, agent_steps: int, curve: _Curve, bar: tqdm) -> None:
        self.policy.learn(agent_steps, callback=_ppo_callback(self.n_agents, curve, bar), tb_log_name="ppo")

    def close(self) -> None:
        pass


def _ppo_config_fields(config: dict) -> dict:
    config = dict(config)
    if "net_arch" in config:
        config["net_arch"] = tuple(config["net_arch"])
    return config


def _ppo_callback(n_agents: int, curve: _Curve, bar: tqdm):
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        """Feeds the progress bar, the curve (one record per finished env copy) and TensorBoard."""

        def _on_step(self) -> bool:
            bar.update(self.training_env.num_envs)
            dones, infos = self.locals["dones"], self.locals["infos"]
            for start in range(0, len(dones), n_agents):
                if dones[start]:
                    slots = infos[start : start + n_agents]
                    ret = float(np.mean([s["episode"]["r"] for s in slots if "episode" in s]))
                    finals = {i: s for i, s in enumerate(slots)}
                    curve.add(self.num_timesteps, ret, finals)
                    for key, value in curve.records[-1].items():
                        if key != "agent_steps":
                            self.logger.record_mean(f"episode/{key}", value)
                    bar.set_postfix(curve.postfix())
            return True

    return Progress()


def _tensorboard_writer(folder: Path):
    """A ``writer(tag, value, step)`` into TensorBoard files, or None if TensorBoard is not installed."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    writer = SummaryWriter(str(folder / "iql"))

    def write(tag, value, step):
        writer.add_scalar(tag, value, step)

    write.close = writer.close
    return write


def _rllib_learner(spec: TrainSpec, run: RunDir, checkpoint: Path | None, **options):
    from policies.rllib_backend import RLlibLearner  # Ray is imported only inside the backend

    return RLlibLearner(spec, run, checkpoint, **options)


LEARNERS = {"iql": IQLLearner, "ppo": PPOLearner, "rllib-ppo": _rllib_learner}


def load_policy(algo: str, path: Path):
    """The policy saved at ``path`` by a run of ``algo``."""
    if algo == "iql":
        from policies.iql import IndependentQ

        return IndependentQ.load(path)
    if algo == "ppo":
        from policies.ppo import SharedPPO

        return SharedPPO.load(path)
    if algo == "rllib-ppo":
        from policies.rllib_backend import RLlibPPO

        return RLlibPPO.load(path)
    raise ValueError(f"run: unknown algo {algo!r} in run.json; known algos are {list(ALGOS)}")


# --- the run ----------------------------------------------------------------------------------


def train(
    spec: TrainSpec,
    folder: str | Path,
    resume: bool = False,
    progress: bool = True,
    learner_options: dict | None = None,
    resume_steps: int | None = None,
) -> dict:
    """Run (or with ``resume``, continue) the training ``spec`` describes into ``folder``.

    A resumed run takes everything from its run.json except the budget, which
    ``resume_steps`` may change (None keeps the saved one). ``learner_options``:
    run-time keywords for the learner that run.json does not record (rllib-ppo:
    ``address`` of a Ray cluster to join)."""
    run = RunDir(Path(folder))
    checkpoint, curve_records = None, []
    if resume:
        saved = TrainSpec.from_run(run)
        print(
            f"resuming {run.root}: {saved.algo} on {saved.env} {saved.env_kwargs} (the saved options; "
            "command-line env and algo options are not used)",
            file=sys.stderr,
        )
        if resume_steps is not None:
            saved.steps = resume_steps  # a resumed run may change its budget; otherwise it keeps its own
            saved.__post_init__()
        spec = saved
        if not run.checkpoint_policy.is_file():
            raise ValueError(f"--resume: no checkpoint in {str(run.checkpoint_dir)!r}; start the run without --resume")
        curve_records = run.read_progress()["curve"]
        checkpoint = run.checkpoint_policy
    elif run.run_json.exists() and (run.checkpoint_policy.exists() or run.policy.exists()):
        raise ValueError(f"--out: {str(run.root)!r} already holds a run; pass --resume to continue it or choose another --out")
    # (a run.json without any policy is a start that failed before its first checkpoint: start afresh)

    learner = LEARNERS[spec.algo](spec, run, checkpoint, **(learner_options or {}))
    run.root.mkdir(parents=True, exist_ok=True)
    write_json(run.run_json, {"spec": asdict(spec), "created": datetime.now(timezone.utc).isoformat(), "version": _version()})
    # The checkpoint is two files (policy, then progress); should a crash fall between the
    # two writes, keep only the curve the saved policy has actually trained through.
    curve_records = [r for r in curve_records if r["agent_steps"] <= learner.agent_steps]
    curve = _Curve(spec.env, curve_records, getattr(learner, "writer", None))
    start_steps = learner.agent_steps
    bar = tqdm(total=spec.steps, initial=min(start_steps, spec.steps), desc=f"train {spec.algo} on {spec.env}", unit="agent-step", disable=not progress)
    t0 = time.perf_counter()
    while learner.agent_steps < spec.steps:
        learner.train_chunk(min(spec.chunk, spec.steps - learner.agent_steps), curve, bar)
        learner.policy.save(run.checkpoint_policy)
        write_json(run.checkpoint_progress, {"agent_steps": learner.agent_steps, "curve": curve.records})
    train_seconds = time.perf_counter() - t0
    bar.close()
    learner.close()
    learner.policy.save(run.policy)

    evaluation = evaluate_run(spec, learner.policy, spec.eval_episodes, progress=progress)
    metrics = {
        "agent_steps": learner.agent_steps,
        "resumed_from_agent_steps": start_steps if resume else None,
        "train_seconds": train_seconds,
        "agent_steps_per_second": (learner.agent_steps - start_steps) / train_seconds if train_seconds > 0 else None,
        "curve": curve.records,
        "evaluation": evaluation,
    }
    write_json(run.metrics, metrics)
    write_text(run.evaluation_md, evaluation["table"] + "\n")
    _plot_curve(spec, curve.records, evaluation, run.curve_png)
    write_gif(spec, learner.policy, run.gif)
    return metrics


def evaluate_run(spec: TrainSpec, policy, episodes: int, progress: bool = True) -> dict:
    """Evaluation figures and the table, for the env kind of ``spec``."""
    from policies.random_policy import RandomPolicy

    env_fn = spec.env_fn()
    probe = env_fn()
    random_policy = RandomPolicy(probe, seed=spec.seed)
    seed = 10_000 + spec.seed  # evaluation episodes never reuse training seeds
    desc = (lambda name: f"eval {name}") if progress else (lambda name: None)
    if spec.env == "warehouse":
        rows = {
            f"trained ({spec.algo})": ev.summarise_warehouse(ev.run_episodes(policy, env_fn, episodes, seed, desc=desc("trained"))),
            "random": ev.summarise_warehouse(ev.run_episodes(random_policy, env_fn, episodes, seed, desc=desc("random"))),
        }
        if not probe.config.continuous:
            from policies.planner import ValueIterationPolicy

            # Each robot follows the exact single-robot optimum and ignores the others: the cost of congestion.
            rows["value iteration (each robot alone)"] = ev.summarise_warehouse(
                ev.run_episodes(ValueIterationPolicy, env_fn, episodes, seed, desc=desc("value iteration"))
            )
        reference = ev.warehouse_upper_reference(spec.env_kwargs)
        return {"rows": rows, "upper_reference": reference, "table": ev.warehouse_table(rows, reference)}
    hiders = [a for a in probe.possible_agents if a.startswith("hider")]
    def mix(hider_policy, seeker_policy):
        return ev.TeamPolicy({a: hider_policy if a in hiders else seeker_policy for a in probe.possible_agents})
    matchups = {
        "trained vs trained": mix(policy, policy),
        "trained hiders vs random seekers": mix(policy, random_policy),
        "random hiders vs trained seekers": mix(random_policy, policy),
        "random vs random": mix(random_policy, random_policy),
    }
    rows = {name: ev.summarise_hide_and_seek(ev.run_episodes(p, env_fn, episodes, seed, desc=desc(name))) for name, p in matchups.items()}
    return {"rows": rows, "table": ev.hide_and_seek_table(rows)}


def _plot_curve(spec: TrainSpec, records: list[dict], evaluation: dict, path: Path) -> None:
    xs = [r["agent_steps"] for r in records]
    key, label, _ = HEADLINES[spec.env]
    series = {"return / agent": (xs, [r["episode_return"] for r in records]), label: (xs, [r[key] for r in records])}
    references = {}
    if spec.env == "warehouse":
        references[f"{label}: random"] = evaluation["rows"]["random"]["deliveries_per_episode"]
        references[f"{label}: upper reference"] = evaluation["upper_reference"]["deliveries_per_episode"]
    plots.learning_curve(path, series, f"{spec.algo} on {spec.env} ({spec.env_kwargs.get('layout', '')})", references)


def write_gif(spec: TrainSpec, policy, path: Path) -> Path:
    """One episode (its first ``gif_steps`` steps) of the trained agents, as an animated GIF."""
    env = spec.env_fn(render_mode="rgb_array")()
    observations, _ = env.reset(seed=20_000 + spec.seed)
    frames = [env.render()]
    for _ in range(spec.gif_steps):
        if not env.agents:
            break
        observations, *_ = env.step(policy.act(observations))
        frames.append(env.render())
    env.close()
    return rendering.save_gif(frames, path, fps=env.metadata["render_fps"])


def _version() -> str:
    from marl import __version__

    return __version__
