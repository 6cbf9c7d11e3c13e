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

import json
import sys
import time
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path

from marl.progress import tqdm

from marl import __version__, interrupts, plots
from marl import render as rendering
from marl.evaluate import run_episodes
from marl.files import check_folder_path, write_json, write_text
from marl.heatmap import save_traffic_map
from marl.runs import RunDir, locked
from policies import registry as policies
from policies.random_policy import RandomPolicy
from policies.training import Curve, TrainSpec

# --- the run ----------------------------------------------------------------------------------


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during training, raised once the checkpoint is saved; its text is the one line to show."""


#: What a run's policy depends on: run.json must still say what the checkpoint was trained with.
TRAINED_FIELDS = ("env", "env_kwargs", "train_overrides", "algo", "algo_config")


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
    ``address`` of a Ray cluster to join). The folder is locked while the run writes it
    (:func:`marl.runs.locked`): a second training into it is refused."""
    run = RunDir(check_folder_path(folder, "--out"))
    if resume:
        run.read_run()  # a clear error for a missing folder, before the lock would make one
    with locked(run.root, "--out"):
        return _train(spec, run, resume, progress, learner_options, resume_steps)


def _train(spec, run, resume, progress, learner_options, resume_steps) -> dict:
    checkpoint, curve_records = None, []
    earlier = {"train_seconds": 0.0, "train_cpu_seconds": 0.0}  # the training time of the parts before this one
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
        progress_record = run.read_progress()
        check_trained_spec(run, spec, progress_record)
        curve_records = progress_record["curve"]
        # (a checkpoint written before the times were recorded: None, the earlier parts' time unknown)
        earlier = {key: progress_record.get(key) for key in earlier}
        checkpoint = run.checkpoint_policy
        target = policies.budget(spec)
        if run.metrics.is_file() and run.policy.is_file() and progress_record.get("agent_steps", 0) >= target:
            print(f"{run.root} is complete: it trained {progress_record['agent_steps']:,} agent-steps of its budget of "
                  f"{target:,}; nothing to do (give --resume a larger --steps to train on)")
            return {"complete": True}
    elif run.run_json.exists() and (run.checkpoint_policy.exists() or run.policy.exists()):
        raise ValueError(f"--out: {str(run.root)!r} already holds a run; pass --resume to continue it or choose another --out")
    # (a run.json without any policy is a start that failed before its first checkpoint: start afresh)

    target, chunk = policies.budget(spec), policies.budget(spec, spec.chunk)
    if target != spec.steps:
        print(f"--steps {spec.steps:,}: {spec.algo} trains in pieces of {policies.steps_granularity(spec):,} agent-steps "
              f"(a PPO rollout, or one step of every agent), so this run trains {target:,} agent-steps", file=sys.stderr)
    learner = policies.learner(spec, run, checkpoint, **(learner_options or {}))
    if checkpoint is not None:
        check_policy_fits(learner.policy, spec, "--resume")
    write_json(run.run_json, {"spec": asdict(spec), "created": datetime.now(timezone.utc).isoformat(), "version": _version()})
    # The checkpoint is two files (policy, then progress); should a crash fall between the
    # two writes, keep only the curve the saved policy has actually trained through.
    curve_records = [r for r in curve_records if r["agent_steps"] <= learner.agent_steps]
    curve = Curve(spec.env, curve_records, learner.writer)
    start_steps = learner.agent_steps
    bar = tqdm(total=target, initial=min(start_steps, target), desc=f"train {spec.algo} on {spec.env}", unit="agent-step", disable=not progress)

    def save_checkpoint() -> None:
        learner.policy.save(run.checkpoint_policy)
        trained = {name: getattr(spec, name) for name in TRAINED_FIELDS}
        write_json(run.checkpoint_progress, {"agent_steps": learner.agent_steps, "curve": curve.records, "trained_spec": trained,
                                             **_total_times(earlier, time.perf_counter() - t0, time.process_time() - cpu0)})

    t0, cpu0 = time.perf_counter(), time.process_time()
    try:
        with interrupts.catching_interrupts():  # Ctrl-C raises at the next bar update (marl.interrupts)
            checked_bar = interrupts.CheckedBar(bar)
            while learner.agent_steps < target:
                learner.train_chunk(min(chunk, target - learner.agent_steps), curve, checked_bar)
                interrupts.raise_if_interrupted()
                save_checkpoint()
    except KeyboardInterrupt:
        interrupts.clear()
        bar.close()
        if hasattr(learner, "on_interrupt"):
            learner.on_interrupt()
        save_checkpoint()
        learner.close()
        raise TrainingInterrupted(
            f"interrupted at {learner.agent_steps:,} agent-steps; resume with "
            f"`marl train {spec.env} --out {run.root} --resume`"
        ) from None
    part_seconds, part_cpu_seconds = time.perf_counter() - t0, time.process_time() - cpu0
    bar.close()
    learner.close()
    learner.policy.save(run.policy)

    evaluation = evaluate_run(spec, learner.policy, spec.eval_episodes, progress=progress, traffic_png=run.traffic_png)
    metrics = {
        "agent_steps": learner.agent_steps,
        "resumed_from_agent_steps": start_steps if resume else None,
        # Training time over every part of the run (None where a part before a resume did not
        # record it), and this part's own: a resumed run's rate is this part's steps over its time.
        **_total_times(earlier, part_seconds, part_cpu_seconds),
        "part_agent_steps": learner.agent_steps - start_steps,
        "part_train_seconds": part_seconds,
        "agent_steps_per_second": (learner.agent_steps - start_steps) / part_seconds if part_seconds > 0 else None,
        # CPU time of this process (other load on a shared machine does not enter it; Ray's or
        # --workers' processes are not counted)
        "part_train_cpu_seconds": part_cpu_seconds,
        "curve": curve.records,
        "evaluation": {k: v for k, v in evaluation.items() if k != "traffic_png"},  # (always the run's traffic.png)
    }
    write_json(run.metrics, metrics)
    write_text(run.evaluation_md, evaluation["table"] + "\n")
    _plot_curve(spec, curve.records, evaluation, run.curve_png)
    write_gif(spec, learner.policy, run.gif)
    return metrics


def _total_times(earlier: dict, seconds: float, cpu_seconds: float) -> dict:
    """``train_seconds`` / ``train_cpu_seconds`` of every part so far: the earlier parts' plus this
    one's (None where the earlier parts' are unknown)."""
    total = lambda before, now: None if before is None else before + now  # noqa: E731
    return {"train_seconds": total(earlier["train_seconds"], seconds),
            "train_cpu_seconds": total(earlier["train_cpu_seconds"], cpu_seconds)}


def summary_line(metrics: dict) -> str:
    """What the training took, in words that hold after a resume: every part, or this part named."""
    total, part, steps = metrics["train_seconds"], metrics["part_train_seconds"], metrics["agent_steps"]
    resumed = metrics.get("resumed_from_agent_steps")
    if resumed is None:
        return f"trained {steps:,} agent-steps in {part:.0f} s"
    this = f"this part: {metrics['part_agent_steps']:,} agent-steps in {part:.0f} s, resumed at {resumed:,}"
    if total is None:
        return f"trained {steps:,} agent-steps ({this}; the time before the resume was not recorded)"
    return f"trained {steps:,} agent-steps in {total:.0f} s over all parts ({this})"


def check_trained_spec(run: RunDir, spec: TrainSpec, progress_record: dict) -> None:
    """Refuse a run.json edited by hand since its checkpoint: what the policy was trained with
    (``trained_spec`` of the checkpoint's progress.json) must be what run.json says."""
    trained = progress_record.get("trained_spec")
    if not isinstance(trained, dict):
        return  # a checkpoint written before progress.json recorded it: the policy's own check must do
    for name in TRAINED_FIELDS:
        says, was = _jsonable(getattr(spec, name)), _jsonable(trained.get(name))
        if says != was:
            if isinstance(says, dict) and isinstance(was, dict):
                keys = sorted(k for k in set(says) | set(was) if says.get(k) != was.get(k))
                detail = "; ".join(f"{name}[{k!r}] is {says.get(k)!r} in run.json, {was.get(k)!r} when trained" for k in keys)
            else:
                detail = f"{name} is {says!r} in run.json, {was!r} when trained"
            raise ValueError(f"run: {str(run.run_json)!r} no longer matches its policy ({detail}); "
                             "restore run.json or train a new run")


def _jsonable(value):
    return json.loads(json.dumps(value, default=list))


def check_policy_fits(policy, spec: TrainSpec, what: str = "run") -> None:
    """Refuse a policy that cannot act in the env the spec describes (other agents, spaces, encoding)."""
    problem = policy.mismatch(spec.env_fn()())
    if problem:
        raise ValueError(f"{what}: the saved policy does not fit {spec.env} {spec.env_kwargs}: {problem}")


def load_run(folder: str | Path, what: str = "run") -> tuple[TrainSpec, object]:
    """The spec and the trained policy of a run folder (policy.zip, else the latest checkpoint),
    refused if run.json no longer matches what the policy was trained with."""
    run = RunDir(Path(folder))
    spec = TrainSpec.from_run(run)
    path = run.policy if run.policy.is_file() else run.checkpoint_policy
    if not path.is_file():
        raise ValueError(f"{what}: {str(folder)!r} holds no policy yet (neither policy.zip nor a checkpoint)")
    if run.checkpoint_progress.is_file():
        try:
            progress_record = run.read_progress()
        except ValueError as error:
            if path != run.policy:
                raise  # the policy is the checkpoint's own: a damaged checkpoint cannot serve
            # The finished policy does not need the checkpoint (only --resume does, and refuses it).
            print(f"warning: {error}; using the finished policy {str(path)!r} without it "
                  "(marl train --resume refuses this run until the checkpoint is restored)", file=sys.stderr)
        else:
            check_trained_spec(run, spec, progress_record)
    policy = policies.load_policy(spec.algo, path)
    check_policy_fits(policy, spec, what)
    return spec, policy


def _torch_seeder():
    """``seed -> None`` that seeds torch's generator, which stochastic trained policies sample
    from (a no-op where torch is not installed: then no torch policy plays)."""
    try:
        import torch
    except ImportError:
        return lambda _seed: None
    return torch.manual_seed


def evaluate_run(spec: TrainSpec, policy, episodes: int, progress: bool = True, seed: int | None = None,
                 traffic_png: Path | None = None) -> dict:  # fmt: skip
    """The evaluation of a trained policy: the env report's match-ups (with the scripted team
    opponents that serve the env, :func:`policies.registry.opponents`) and the baselines that
    serve the env, ``episodes`` seeded episodes each, summarised and tabulated by the env's report.

    ``seed``: of the first episode (default ``10_000 + spec.seed``: never a training seed); an
    env's report may ask for stochastic play (``EVAL_DETERMINISTIC = False``; torch's generator is
    then seeded with ``seed``). Each row starts from the same random state (torch's, the random
    players'), so its figures are the same whatever rows come before it: a new scripted opponent
    leaves the other rows' figures as they were. When the report
    offers ``traffic_recorder(env)`` (the warehouse's), every row's episodes are recorded too:
    the maps go into the result (``"traffic"``) and, given ``traffic_png``, one picture
    (:func:`marl.heatmap.save_traffic_map`)."""
    report = spec.entry.load_report()
    env_fn = spec.env_fn()
    probe = env_fn()
    random_policy = RandomPolicy(probe, seed=spec.seed)
    seed = 10_000 + spec.seed if seed is None else seed  # evaluation episodes never reuse training seeds
    deterministic = getattr(report, "EVAL_DETERMINISTIC", True)
    seed_torch = _torch_seeder() if not deterministic else (lambda _seed: None)
    opponents = policies.opponents(probe)
    extra = {"opponents": opponents} if opponents else {}
    rows_policies = report.matchups(policy, f"trained ({spec.algo})", random_policy, probe, **extra)
    rows_policies.update(policies.baselines(probe))
    make_recorder = getattr(report, "traffic_recorder", None)
    rows, traffic = {}, {}
    for name, p in rows_policies.items():
        recorder = traffic[name] = make_recorder(probe) if make_recorder is not None else None
        # Every row from the same random state (torch's, the random players'): its figures do not
        # hang on the rows played before it.
        seed_torch(seed)
        random_policy.restart()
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
