"""A training run, top to bottom: learner, chunks with checkpoints, evaluation, pictures.

``train(spec, folder)`` is what ``marl train`` does:

1. write ``run.json`` (or, with ``resume``, read it and the latest checkpoint);
2. train in chunks of ``checkpoint_every`` agent-steps, with a progress bar
   showing the live return and the env's headline figure (deliveries per
   episode, hidden fraction), TensorBoard scalars, and an atomic checkpoint
   (policy + curve so far) after every chunk;
3. save the final policy, evaluate it in the match-ups of the env's report
   (random play, the planners of :func:`policies.registry.baselines`, the
   env's exact references), and write ``metrics.json``,
   ``learning_curve.png``, ``evaluation.md``, ``episode.gif`` and, where the
   env's report records traffic (the warehouse), ``traffic.png``.

The learner comes from :mod:`policies.registry`, every figure's meaning from the
env's registry entry: nothing here names an env or an algorithm.

An interrupted run loses at most one chunk: ``resume=True`` continues from
the last checkpoint to the same (or a new) ``steps`` target.
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path

from tqdm import tqdm

from marl import __version__, plots
from marl import render as rendering
from marl.evaluate import run_episodes
from marl.files import write_json, write_text
from marl.heatmap import save_traffic_map
from marl.runs import RunDir
from policies import registry as policies
from policies.random_policy import RandomPolicy
from policies.training import Curve, TrainSpec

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

    learner = policies.learner(spec, run, checkpoint, **(learner_options or {}))
    run.root.mkdir(parents=True, exist_ok=True)
    write_json(run.run_json, {"spec": asdict(spec), "created": datetime.now(timezone.utc).isoformat(), "version": _version()})
    # The checkpoint is two files (policy, then progress); should a crash fall between the
    # two writes, keep only the curve the saved policy has actually trained through.
    curve_records = [r for r in curve_records if r["agent_steps"] <= learner.agent_steps]
    curve = Curve(spec.env, curve_records, learner.writer)
    start_steps = learner.agent_steps
    bar = tqdm(total=spec.steps, initial=min(start_steps, spec.steps), desc=f"train {spec.algo} on {spec.env}", unit="agent-step", disable=not progress)
    t0, cpu0 = time.perf_counter(), time.process_time()
    while learner.agent_steps < spec.steps:
        learner.train_chunk(min(spec.chunk, spec.steps - learner.agent_steps), curve, bar)
        learner.policy.save(run.checkpoint_policy)
        write_json(run.checkpoint_progress, {"agent_steps": learner.agent_steps, "curve": curve.records})
    train_seconds, train_cpu_seconds = time.perf_counter() - t0, time.process_time() - cpu0
    bar.close()
    learner.close()
    learner.policy.save(run.policy)

    evaluation = evaluate_run(spec, learner.policy, spec.eval_episodes, progress=progress, traffic_png=run.traffic_png)
    metrics = {
        "agent_steps": learner.agent_steps,
        "resumed_from_agent_steps": start_steps if resume else None,
        "train_seconds": train_seconds,
        "agent_steps_per_second": (learner.agent_steps - start_steps) / train_seconds if train_seconds > 0 else None,
        # CPU time of this process (other load on a shared machine does not enter it; Ray's or
        # --workers' processes are not counted)
        "train_cpu_seconds": train_cpu_seconds,
        "curve": curve.records,
        "evaluation": evaluation,
    }
    write_json(run.metrics, metrics)
    write_text(run.evaluation_md, evaluation["table"] + "\n")
    _plot_curve(spec, curve.records, evaluation, run.curve_png)
    write_gif(spec, learner.policy, run.gif)
    return metrics


def evaluate_run(spec: TrainSpec, policy, episodes: int, progress: bool = True, seed: int | None = None,
                 traffic_png: Path | None = None) -> dict:  # fmt: skip
    """The evaluation of a trained policy: the env report's match-ups (with the scripted team
    opponents that serve the env, :func:`policies.registry.opponents`) and the baselines that
    serve the env, ``episodes`` seeded episodes each, summarised and tabulated by the env's report.

    ``seed``: of the first episode (default ``10_000 + spec.seed``: never a training seed); an
    env's report may ask for stochastic play (``EVAL_DETERMINISTIC = False``). When the report
    offers ``traffic_recorder(env)`` (the warehouse's), every row's episodes are recorded too:
    the maps go into the result (``"traffic"``) and, given ``traffic_png``, one picture
    (:func:`marl.heatmap.save_traffic_map`)."""
    report = spec.entry.load_report()
    env_fn = spec.env_fn()
    probe = env_fn()
    random_policy = RandomPolicy(probe, seed=spec.seed)
    seed = 10_000 + spec.seed if seed is None else seed  # evaluation episodes never reuse training seeds
    deterministic = getattr(report, "EVAL_DETERMINISTIC", True)
    if not deterministic:
        try:  # stochastic trained policies sample from torch's generator: seed it too
            import torch
        except ImportError:  # no torch, no torch policy to seed
            pass
        else:
            torch.manual_seed(seed)
    opponents = policies.opponents(probe)
    extra = {"opponents": opponents} if opponents else {}
    rows_policies = report.matchups(policy, f"trained ({spec.algo})", random_policy, probe, **extra)
    rows_policies.update(policies.baselines(probe))
    make_recorder = getattr(report, "traffic_recorder", None)
    rows, traffic = {}, {}
    for name, p in rows_policies.items():
        recorder = traffic[name] = make_recorder(probe) if make_recorder is not None else None
        records = run_episodes(p, env_fn, episodes, seed, deterministic=deterministic, desc=f"eval {name}" if progress else None, recorder=recorder)
        rows[name] = report.summarise(records)
    references = report.references(spec.env_kwargs)
    out = {"rows": rows, **references, "table": report.table(rows, references)}
    if make_recorder is not None:
        out["traffic"] = {name: recorder.summary() for name, recorder in traffic.items()}
        if traffic_png is not None:
            out["traffic_png"] = str(save_traffic_map(traffic_png, traffic))
    return out


def _plot_curve(spec: TrainSpec, records: list[dict], evaluation: dict, path: Path) -> None:
    report = spec.entry.load_report()
    key, label = report.HEADLINE
    xs = [r["agent_steps"] for r in records]
    panels = getattr(report, "CURVE_PANELS", (("episode_return", "return / agent"), (key, label)))
    series = {name: (xs, [r.get(field, float("nan")) for r in records]) for field, name in panels}
    title = f"{spec.algo} on {spec.env} ({spec.env_kwargs.get('layout', '')})"
    plots.learning_curve(path, series, title, report.curve_references(evaluation))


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
    return __version__
