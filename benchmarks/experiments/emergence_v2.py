"""Emergence benchmark, second design: PPO self-play on hide_and_seek_v2 with a success-gated ladder.

One command (``python benchmarks/experiments/emergence_v2.py``) trains :data:`RECIPE` (the self-play
recipe of :mod:`policies.hide_and_seek.selfplay` on hide_and_seek_v2, the game tuned for
learnability): the curriculum arenas climb the ladder of :mod:`policies.hide_and_seek.ladder`
(plank across the door -> beside it -> near it -> anywhere in the room -> the default game), moved
only on the hiders' success against the learner's seekers *and* against the seekers' opponent
pool (past seekers and the scripted raiders); a few arenas play the default game throughout.
Training is resumable and checkpointed into ``--work`` like the first design's
(``benchmarks/experiments/emergence.py``, whose run-folder writers this script reuses). Then it
writes the run folder ``--out`` (default ``benchmarks/results/emergence_v2/``), which ``marl eval``
reads, with everything the first design's has (evaluation on the default game with the curriculum
off, targets over training, curves, phase GIFs, the scripted table) and the ladder:

- ``ladder.json``: the rungs, every move (agent-steps, CPU seconds, from, to, why, the means that
  decided it) and the first time each rung was held (hidden >= the advance threshold against
  every group of seekers);
- ``ladder.md``: the measured rungs as a table; ``ladder.png``: the rung over training with the
  hidden fraction and fort rate of the curriculum arenas and of the pool arenas;
- ``evaluation_check_only.*``: the trained hiders against seekers written for the check only
  (:mod:`benchmarks.experiments.check_seekers`), which no training ever met;
- ``ladder_end.gif`` / ``.png``: an episode of the trained hiders on the rung where the ladder
  ended, against the raiders that go round boxes (where it stalled, what they do there);
- ``preparation_end.*``: how those hiders leave the door at the end of preparation, there, on the
  rung below and on the default game (door covered by any plank, fort, the nearest plank's gap).

``--report-only`` writes the run folder from ``--work`` without training; ``--rungs-only`` checks
each rung with scripted players before any training (``rungs.md`` / ``.json``: fort builders,
hiders that only hide and random hiders against both raiders, from each rung's start;
``rungs.png``: one frame of each start).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: benchmarks/<group>/<name>.py)
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.experiments import emergence as first_design  # noqa: E402
import numpy as np  # noqa: E402

from marl.files import read_json, write_json, write_text  # noqa: E402
from policies.hide_and_seek.emergence import smooth, train  # noqa: E402
from policies.hide_and_seek.ladder import DEFAULT_RUNGS, Rung  # noqa: E402
from policies.hide_and_seek.selfplay import SelfPlayConfig  # noqa: E402

ENV_NAME = "hide_and_seek_v2"
ENV_KWARGS: dict = {}  # hide_and_seek_v2's defaults: the quadrant, 2 v 2, 2 planks, 48 + 48 steps

#: The second design's recipe: one rollout is one 96-step episode of 16 arenas; the ladder in place
#: of the clocked curriculum (clock = agent-steps, used only to start the default-game arenas);
#: 10 of the 16 arenas (the last curriculum ones; 6 until the eighth run) have their seekers played
#: by the pool (three in four episodes the scripted raiders that go round boxes, the rest past
#: seekers once snapshots exist: the fourth run's own seekers never learnt to enter the room on the
#: plank rungs, so the raiders are the pressure the hiders meet there, half the pool's episodes in
#: that run); 2
#: arenas play the default game from 2M agent-steps on; no hider pool. The pool's script is the
#: raiders that go round boxes, not the plain raiders: a plank lying in a plain raider's way stops
#: it, so against them the first run held the three plank rungs in 2.2M agent-steps with forts in
#: 0.09 of episodes (its gate measured the raiders' blindness, not the hiders' shelter). The plain
#: raiders and the check-only seekers are seekers the hiders never meet in training. The ladder's
#: gate reads the learner's seekers, the past seekers and the raiders each apart: in a second
#: run that pooled the last two, weak past seekers (0.96 hidden) lifted the strong raiders (0.30)
#: to the threshold and the ladder climbed to "in the room" with no fort. Hidden layers
#: 64-64 (tanh): half the first design's width, for speed. The first policy presses lock (and
#: unlock) a tenth of the steps, not a third: an even start locked a plank where it lay within a
#: few steps, and the habit outlived the rungs that paid for it.
RECIPE = SelfPlayConfig(
    n_envs=16, n_steps=96, batch_size=1536, curriculum=(), curriculum_gate=None,
    ladder=tuple(r.to_json() for r in DEFAULT_RUNGS), ladder_gate=(0.7, 0.3, 150),
    seeker_pool_share=0.625, seeker_pool_scripted=("raiding-around-boxes",), seeker_pool_scripted_share=0.75, net_arch=(64, 64),
    pool_share=0.0, default_game_share=0.125, default_game_clock=2_000_000, lock_prior=0.1,
)  # fmt: skip


def env_fn(**extra):
    from envs import hide_and_seek_v2

    return hide_and_seek_v2.parallel_env(**ENV_KWARGS, **extra)


def ladder_markdown(state: dict) -> str:
    """The measured rungs: when each was first held (agent-steps, CPU time, the hidden fraction against each group of seekers)."""
    groups = sorted({g for held in state["held"].values() for g in held["hidden"]} | set(state.get("windows", {})))
    lines = ["| rung | start | first held at (agent-steps) | CPU time | " + " | ".join(f"hidden vs {g}" for g in groups) + " |",
             "|---|---|---|---|" + "---|" * len(groups)]  # fmt: skip
    for i, (name, knobs) in enumerate(state["rungs"]):
        held = state["held"].get(name)
        start = ", ".join(f"{k} {v:g}" for k, v in knobs) or "the default game"
        if held is None:
            lines.append(f"| {i}. {name} | {start} | not held | |" + " |" * len(groups))
            continue
        cells = [f"{held['hidden'][g]:.2f}" if held["hidden"].get(g) is not None else "" for g in groups]
        lines.append(f"| {i}. {name} | {start} | {held['agent_steps']:,} | {held['cpu_seconds'] / 60:.1f} min | " + " | ".join(cells) + " |")
    moves = state["events"]
    lines += ["", f"{len(moves)} moves; the ladder ended on rung {state['position']} ({state['rungs'][state['position']][0]})."]
    return "\n".join(lines)


def plot_ladder(path: Path, records: list[dict], state: dict) -> Path:
    """The rung over training, and the hidden fraction / fort rate of the ladder's episodes by seekers' group."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ladder_records = [r for r in records if r.get("curriculum_arena", True) and r.get("rung", -1) >= 0]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    steps = [r["agent_steps"] for r in ladder_records]
    axes[0].step(steps, [r["rung"] for r in ladder_records], where="post", color="#204a87")
    axes[0].set_yticks(range(len(state["rungs"])), [f"{i}. {name}" for i, (name, _) in enumerate(state["rungs"])], fontsize=7)
    axes[0].set_ylabel("rung")
    axes[0].set_title("hide_and_seek_v2: the success-gated ladder")
    window = max(10, len(ladder_records) // 200)
    for key, ax, label in (("hidden_fraction", axes[1], "hidden fraction"), ("fort", axes[2], "fort rate (end of prep)")):
        for group, colour in (("learner", "#204a87"), ("past", "#75507b"), ("raiding-around-boxes", "#c4a000"), ("raiding", "#ce5c00")):
            rows = [r for r in ladder_records if r.get("seeker_opponent", "learner") == group]
            name = f"vs {group} seekers"
            if rows:
                ax.plot([r["agent_steps"] for r in rows], smooth([r[key] for r in rows], window), color=colour, label=name)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[1].axhline(state["advance"], color="#4e9a06", ls="--", lw=1, label="advance")
    axes[1].axhline(state["retreat"], color="#cc0000", ls="--", lw=1, label="retreat")
    axes[1].legend(fontsize=7)
    axes[2].set_xlabel("agent-steps")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_ladder(work: Path, out: Path) -> None:
    progress = read_json(work / "progress.json", "progress")
    state = progress.get("ladder")
    if state is None:
        print("no ladder in the training folder: its recipe had none")
        return
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "ladder.json", state)
    write_text(out / "ladder.md", ladder_markdown(state) + "\n")
    plot_ladder(out / "ladder.png", progress["curve"], state)
    print(ladder_markdown(state))


def rung_env(rung: Rung):
    """A game whose every reset plays ``rung``'s start (its knobs set on the env itself)."""
    env = env_fn()
    for knob, value in rung.values().items():
        setattr(env, knob, value)
    return env


def rung_table(episodes: int, seed: int = 4000, rungs=DEFAULT_RUNGS) -> dict:
    """Each of ``rungs`` checked with scripted players before any training: the fort builders, the hiders
    that only hide, and random hiders, against the raiders and the raiders that go round boxes,
    ``episodes`` seeded episodes per cell from the rung's start (hidden fraction, fort rate)."""
    from policies.hide_and_seek.emergence import RandomPolicy, TeamPolicy, run_episodes
    from policies.hide_and_seek.scripted import FortBuildingHiders, HidingHiders, RaidingAroundBoxes, RaidingSeekers

    hiders = {"fort-building": FortBuildingHiders, "hiding": HidingHiders, "random": lambda e: RandomPolicy(e, 1)}
    seekers = {"raiding": RaidingSeekers, "raiding-around-boxes": RaidingAroundBoxes}
    rows = []
    for i, rung in enumerate(rungs):
        for hn, hf in hiders.items():
            for sn, sf in seekers.items():
                def make(e, hf=hf, sf=sf):
                    h, s = hf(e), sf(e)
                    return TeamPolicy({a: h if a.startswith("hider") else s for a in e.possible_agents})

                runs = run_episodes(make, lambda rung=rung: rung_env(rung), episodes, seed, desc=f"rung {i} {hn} vs {sn}")
                infos = [r["final_infos"]["hider_0"] for r in runs]
                rows.append({"rung": i, "name": rung.name, "hiders": hn, "seekers": sn, "episodes": episodes,
                             "hidden_fraction": float(np.mean([x["hidden_fraction"] for x in infos])),
                             "fort_rate": float(np.mean([x["fort"] for x in infos]))})  # fmt: skip
    return {"episodes": episodes, "seed": seed, "rows": rows}


def rung_markdown(table: dict) -> str:
    lines = ["| rung | hiders | vs raiding: hidden (fort) | vs raiding-around-boxes: hidden (fort) |", "|---|---|---|---|"]
    cells = {(r["rung"], r["hiders"], r["seekers"]): r for r in table["rows"]}
    for (rung, hiders) in dict.fromkeys((r["rung"], r["hiders"]) for r in table["rows"]):
        parts = [f"{cells[(rung, hiders, s)]['hidden_fraction']:.2f} ({cells[(rung, hiders, s)]['fort_rate']:.2f})" for s in ("raiding", "raiding-around-boxes")]
        lines.append(f"| {rung}. {cells[(rung, hiders, 'raiding')]['name']} | {hiders} | {parts[0]} | {parts[1]} |")
    return "\n".join(lines)


def rung_frames(path: Path, seed: int = 4000, rungs=DEFAULT_RUNGS) -> Path:
    """One frame per rung of ``rungs``: the start of an episode from its knobs (seed ``seed``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(rungs), figsize=(3.0 * len(rungs), 3.4), squeeze=False)
    for ax, (i, rung) in zip(axes[0], enumerate(rungs)):
        env = env_fn(render_mode="rgb_array")
        env.reset(seed=seed, options=rung.values())
        ax.imshow(env.render())
        ax.set_title(f"rung {i}: {rung.name}", fontsize=8)
        ax.axis("off")
    fig.suptitle("hide_and_seek_v2: the ladder's starts (seed %d)" % seed, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_check_only(out: Path, episodes: int, seed: int = 50_000) -> dict:
    """The trained hiders (``out``'s policy) against the seekers written for the check only
    (:class:`benchmarks.experiments.check_seekers.LineOfSightSeekers`), on the default game:
    ``evaluation_check_only.json`` / ``.md``."""
    import torch

    from benchmarks.experiments.check_seekers import LineOfSightSeekers
    from envs.hide_and_seek import report
    from marl.evaluate import run_episodes
    from policies.hide_and_seek.emergence import RandomPolicy
    from policies.ppo import SharedPPO

    policy = SharedPPO.load(out / "policy.zip")
    probe = env_fn()
    rows = report.matchups(policy, report.TRAINED, RandomPolicy(probe, seed=seed), probe, opponents={"line-of-sight (check only)": LineOfSightSeekers})
    torch.manual_seed(seed)
    name = f"{report.TRAINED} vs line-of-sight (check only)"
    summary = report.summarise(run_episodes(rows[name], env_fn, episodes, seed, deterministic=False))
    write_json(out / "evaluation_check_only.json", {name: summary})
    line = f"{name}: hidden {summary['hidden_fraction']:.2f} ± {summary['hidden_fraction_se']:.2f}, fort {summary['fort_rate']:.2f}, {episodes} stochastic episodes"
    write_text(out / "evaluation_check_only.md", line + "\n")
    print(line)
    return summary


def write_rung_frames(out: Path, work: Path, seed: int = 60_000) -> None:
    """Frames of the trained policy where the ladder stands at the end: ``ladder_end.gif`` (one
    episode from the rung's start, the trained hiders against the raiders that go round boxes)
    and ``ladder_end.png`` (its first step, the end of preparation, and two play steps)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marl import render as rendering
    from marl.evaluate import TeamPolicy
    from policies.hide_and_seek.scripted import RaidingAroundBoxes
    from policies.ppo import SharedPPO

    state = read_json(work / "progress.json", "progress").get("ladder")
    if state is None:
        return
    rung = Rung.from_json(state["rungs"][state["position"]])  # the run's own ladder (the default's may have changed since)
    env = env_fn(render_mode="rgb_array")
    trained, seekers = SharedPPO.load(out / "policy.zip"), RaidingAroundBoxes(env)
    team = TeamPolicy({a: trained if a.startswith("hider") else seekers for a in env.possible_agents})
    observations, _ = env.reset(seed=seed, options=rung.values())
    frames = [env.render()]
    while env.agents:
        observations, *_ = env.step(team.act(observations, deterministic=False))
        frames.append(env.render())
    rendering.save_gif(frames[::2], out / "ladder_end.gif", fps=env.metadata["render_fps"] // 2)
    prep = env.config.prep_steps
    picks = [0, prep // 2, prep, min(len(frames) - 1, prep + 24)]
    fig, axes = plt.subplots(1, len(picks), figsize=(3.2 * len(picks), 3.6))
    for ax, k in zip(axes, picks):
        ax.imshow(frames[k])
        ax.set_title(f"step {k}", fontsize=8)
        ax.axis("off")
    fig.suptitle(f"trained hiders vs raiders round boxes on rung {state['position']} ({rung.name}), where the ladder ended", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "ladder_end.png", dpi=100)
    plt.close(fig)


class _DoorAtPreparationEnd:
    """A :func:`marl.evaluate.run_episodes` recorder: the door as the last step of preparation leaves
    it, in the env the episodes run in (``env``, set when it is made): covered by any plank (locked
    or not), a fort (hider-locked planks), and the plank nearest each door's covering pose (the worst door)."""

    def __init__(self):
        self.env, self.rows, self._step = None, [], 0

    def begin(self, infos) -> None:
        self._step = 0

    def record(self, infos) -> None:
        from envs.hide_and_seek import forts

        self._step += 1
        env = self.env
        if self._step != env.config.prep_steps:
            return
        wall, dims, doors = env.config.wall_thickness, env.config.box_dimensions, env.room.doors
        covered = all(forts.door_covered(door, wall, env.box_positions, env.box_angles, env.arena.box_half_extents,
                                         env.arena.static_boxes) for door in doors)  # fmt: skip
        gaps = [float(np.min(np.hypot(*(env.box_positions - forts.covering_pose(door, wall, dims)[0]).T))) for door in doors]
        self.rows.append({"covered": covered, "fort": bool(infos["hider_0"]["fort"]), "plank_to_pose": max(gaps)})


def preparation_end(out: Path, work: Path, episodes: int, seed: int = 70_000) -> dict:
    """How the trained hiders leave the door at the end of preparation, against the raiders that go
    round boxes, on the rung where the ladder ended, the rung below it and the default game
    (``preparation_end.json`` / ``.md``): the door covered by any plank (locked or not), a fort
    (covered by hider-locked planks), the plank nearest each door's covering pose (metres; the
    worst door), and the hidden fraction over play, with the door covered and without."""
    from marl.evaluate import TeamPolicy, run_episodes
    from policies.hide_and_seek.scripted import RaidingAroundBoxes
    from policies.ppo import SharedPPO

    state = read_json(work / "progress.json", "progress").get("ladder")
    if state is None:
        return {}
    trained = SharedPPO.load(out / "policy.zip")

    def against_raiders(env):
        seekers = RaidingAroundBoxes(env)  # one team player for both seekers
        return TeamPolicy({a: trained if a.startswith("hider") else seekers for a in env.possible_agents})

    rungs = [Rung.from_json(state["rungs"][k]) for k in sorted({max(state["position"] - 1, 0), state["position"]})]
    table = {}
    for rung in rungs + ([] if not rungs[-1].knobs else [Rung("default game", ())]):  # (the default game: no knobs)
        door = _DoorAtPreparationEnd()

        def make_env(rung=rung):
            door.env = rung_env(rung)
            return door.env

        runs = run_episodes(against_raiders, make_env, episodes, seed, deterministic=False, recorder=door)
        rows = [{**row, "hidden": run["final_infos"]["hider_0"]["hidden_fraction"]} for row, run in zip(door.rows, runs)]
        hidden = {flag: [r["hidden"] for r in rows if r["covered"] == flag] for flag in (True, False)}
        table[rung.name] = {**{key: float(np.mean([r[key] for r in rows])) for key in ("covered", "fort", "plank_to_pose", "hidden")},
                            "hidden_if_covered": float(np.mean(hidden[True])) if hidden[True] else None,
                            "hidden_if_not": float(np.mean(hidden[False])) if hidden[False] else None, "episodes": episodes}  # fmt: skip
    write_json(out / "preparation_end.json", table)
    cell = lambda v: "" if v is None else f"{v:.2f}"  # noqa: E731
    lines = ["| start | door covered (any plank) | fort | nearest plank to the covering pose (m) | hidden over play | hidden, door covered | hidden, not covered |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]  # fmt: skip
    lines += [f"| {name} | {cell(r['covered'])} | {cell(r['fort'])} | {cell(r['plank_to_pose'])} | {cell(r['hidden'])} | "
              f"{cell(r['hidden_if_covered'])} | {cell(r['hidden_if_not'])} |" for name, r in table.items()]  # fmt: skip
    write_text(out / "preparation_end.md", "\n".join(lines) + f"\n\n(the trained hiders vs the raiders round boxes, {episodes} stochastic episodes each, seeds {seed} on)\n")
    return table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    first_design.run_arguments(parser, "emergence_v2", steps=80_000_000, target_checkpoints=8, target_episodes=40, scripted_episodes=60)
    parser.add_argument("--net-arch", type=int, nargs="+", default=list(RECIPE.net_arch), help="hidden layer sizes")
    parser.add_argument("--activation", default=RECIPE.activation, help="tanh or relu")
    parser.add_argument("--rungs-only", action="store_true", help="only check the rungs with scripted players (rungs.md / .json / .png in --out)")
    parser.add_argument("--rung-episodes", type=int, default=40, help="episodes per cell of the rungs' check")
    args = parser.parse_args(argv)
    if args.rungs_only:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        table = rung_table(args.rung_episodes)
        write_json(out / "rungs.json", table)
        write_text(out / "rungs.md", rung_markdown(table) + "\n")
        rung_frames(out / "rungs.png")
        print(rung_markdown(table))
        return 0
    config = replace(RECIPE, net_arch=tuple(args.net_arch), activation=args.activation)
    if not args.report_only:
        train(args.work, config, env_fn, steps=args.steps, chunk=args.chunk, seed=args.seed, minutes=args.minutes)
    write_ladder(Path(args.work), Path(args.out))
    first_design.write(args, config, env_fn, ENV_KWARGS, env_name=ENV_NAME)
    write_check_only(Path(args.out), args.eval_episodes)
    write_rung_frames(Path(args.out), Path(args.work))
    preparation_end(Path(args.out), Path(args.work), min(args.eval_episodes, 40))
    return 0


if __name__ == "__main__":
    sys.exit(main())
