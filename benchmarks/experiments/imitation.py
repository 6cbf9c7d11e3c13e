"""Can the self-play recipe's network imitate the scripted fort builders? Behaviour cloning on hide_and_seek_v1.

The emergence runs (``benchmarks/experiments/emergence.py``) learn forts from scratch and plateau far below
the scripted builders. A warm start (clone the builders, then self-play) was the next thing to
try; this benchmark measures its first half: whether the recipe's actor (the masked observation,
no memory) can reproduce the builders at all. Each row clones a fresh model of the recipe
(:func:`policies.hide_and_seek.selfplay.selfplay_model`, ``--arch`` hidden layers) on the same demonstrations
(:func:`policies.hide_and_seek.imitation.collect_demonstrations`: the fort builders against the raiders,
``--episodes`` episodes; both teams are cloned, as the shared network plays both), then plays
its hiders against the raiders:

- ``recipe actor``: the actor reads only the agent's own observation, as in training;
- ``recipe actor + DAgger``: then ``--dagger-rounds`` rounds in which the clone plays the hiders
  and the builders label every step it reaches (``--dagger-episodes`` each), refitted on all;
- ``actor reads the state``: the actor also reads ``state()`` (what the builders read), which
  says whether the masked view is what stops it;
- ``scripted builders``: the teacher, on the evaluation seeds.

Columns: held-out agreement (the share of the hiders' steps of 30 fresh demonstration episodes
whose demonstrated action is the clone's most likely one, per action component: drive x, drive y,
turn, grab, lock), then hidden fraction and fort rate against the raiders over ``--eval-episodes``
stochastic episodes (standard errors). Prints a table and writes ``--out`` (JSON).

    python benchmarks/experiments/imitation.py [--episodes 1000] [--epochs 60] [--arch 256,256] [--out benchmarks/results/imitation.json]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: benchmarks/<group>/<name>.py)
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from envs.hide_and_seek import report  # noqa: E402
from marl.evaluate import TeamPolicy, markdown_table, run_episodes  # noqa: E402
from marl.files import write_json  # noqa: E402
from policies.hide_and_seek.imitation import Demonstrations, action_agreement, clone, collect_demonstrations  # noqa: E402
from policies.ppo import SharedPPO  # noqa: E402
from policies.hide_and_seek.scripted import FortBuildingHiders, RaidingSeekers  # noqa: E402
from policies.hide_and_seek.selfplay import SelfPlayConfig, StateObservations, selfplay_model  # noqa: E402

DEMO_SEED, HELD_OUT_SEED, EVAL_SEED, DAGGER_SEED = 50_000, 90_000, 20_000, 60_000


def env_fn():
    from envs import hide_and_seek_v1

    return hide_and_seek_v1.parallel_env()


def against_raiders(hiders, episodes: int) -> dict:
    """Hidden fraction and fort rate of ``hiders`` (``env -> policy``) against the raiders, stochastic play."""

    def team(env):
        h, s = hiders(env), RaidingSeekers(env.unwrapped)
        return TeamPolicy({a: h if a.startswith("hider") else s for a in env.possible_agents})

    records = run_episodes(team, lambda: StateObservations(env_fn()), episodes, seed=EVAL_SEED, deterministic=False)
    figures = report.summarise(records)
    return {key: figures[key] for key in ("hidden_fraction", "hidden_fraction_se", "fort_rate", "fort_rate_se")}


def recipe_model(config: SelfPlayConfig, reads_state: bool):
    """A fresh model of the recipe; ``reads_state``: its actor reads the whole input, the state too."""
    model, vec = selfplay_model(lambda **kw: env_fn(), config, seed=0)
    if not reads_state:
        return model
    from stable_baselines3 import PPO

    from policies.hide_and_seek.selfplay import StateCriticPolicy

    size = int(vec.observation_space.shape[0])
    return PPO(StateCriticPolicy, vec, policy_kwargs={"actor_size": size, "net_arch": list(config.net_arch)},
               seed=0, device="cpu", **config.ppo_kwargs())  # fmt: skip


def hiders_only(demos: Demonstrations) -> Demonstrations:
    """The hiders' steps of ``demos`` (the team flag of each observation is 1)."""
    team = env_fn().observation_layout.slice("team").start
    keep = demos.observations[:, team] == 1.0
    return Demonstrations(demos.observations[keep], demos.actions[keep], demos.returns[keep], demos.forts, demos.hidden_fractions)


def joined(a: Demonstrations, b: Demonstrations) -> Demonstrations:
    return Demonstrations(*(np.concatenate([getattr(a, f), getattr(b, f)]) for f in ("observations", "actions", "returns", "forts", "hidden_fractions")))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000, help="demonstration episodes")
    parser.add_argument("--epochs", type=int, default=60, help="behaviour-cloning epochs")
    parser.add_argument("--arch", default="256,256", help="hidden layers of actor and critic")
    parser.add_argument("--dagger-rounds", type=int, default=2)
    parser.add_argument("--dagger-episodes", type=int, default=150, help="episodes per DAgger round")
    parser.add_argument("--eval-episodes", type=int, default=60)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "imitation.json"))
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    arch = tuple(int(x) for x in args.arch.split(","))
    # The recipe's network as it was when this benchmark was measured: one shared set of layers, no pool.
    config = SelfPlayConfig(net_arch=arch, curriculum=(), curriculum_gate=None, default_game_share=0.0, pool_share=0.0, team_networks=False)
    t0 = time.perf_counter()
    demos = collect_demonstrations(env_fn, args.episodes, DEMO_SEED, config.gamma)
    held_out = hiders_only(collect_demonstrations(env_fn, 30, HELD_OUT_SEED, config.gamma, progress=False))
    rows = {}

    def row(name, model, history):
        rows[name] = {"agreement": action_agreement(model, held_out).round(4).tolist(), "final_nll": history[-1]["nll"],
                      **against_raiders(lambda env: SharedPPO(model), args.eval_episodes)}  # fmt: skip
        print(f"{name}: {rows[name]} ({time.perf_counter() - t0:.0f} s)", flush=True)

    masked = recipe_model(config, reads_state=False)
    row("recipe actor", masked, clone(masked, demos, epochs=args.epochs))
    if args.dagger_rounds:
        aggregate, history = demos, []
        for k in range(args.dagger_rounds):
            visited = collect_demonstrations(env_fn, args.dagger_episodes, DAGGER_SEED + 1000 * k, config.gamma, learner=SharedPPO(masked))
            aggregate = joined(aggregate, visited)
            history = clone(masked, aggregate, epochs=max(1, args.epochs // 3), seed=k + 1)
        row(f"recipe actor + {args.dagger_rounds} DAgger rounds", masked, history)
    full = recipe_model(config, reads_state=True)
    row("actor reads the state", full, clone(full, demos, epochs=args.epochs))
    teacher = against_raiders(lambda env: FortBuildingHiders(env.unwrapped), args.eval_episodes)
    rows["scripted builders"] = {"agreement": [1.0] * demos.actions.shape[1], "final_nll": None, **teacher}

    table = markdown_table(
        ["hiders (vs raiders)", "agreement x / y / turn / grab / lock", "hidden fraction", "fort rate"],
        [[name, " / ".join(f"{a:.3f}" for a in r["agreement"]), f"{r['hidden_fraction']:.2f} ± {r['hidden_fraction_se']:.2f}",
          f"{r['fort_rate']:.2f} ± {r['fort_rate_se']:.2f}"] for name, r in rows.items()],
    )  # fmt: skip
    print(table)
    write_json(Path(args.out), {
        "episodes": args.episodes, "samples": len(demos), "epochs": args.epochs, "arch": list(arch),
        "dagger_rounds": args.dagger_rounds, "dagger_episodes": args.dagger_episodes, "eval_episodes": args.eval_episodes,
        "teacher_demonstrations": {"fort_rate": float(demos.forts.mean()), "hidden_fraction": float(demos.hidden_fractions.mean())},
        "rows": rows, "seconds": time.perf_counter() - t0, "machine": platform.platform(),
    })  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
