"""The hide-and-seek frames the README and docs/envs/hide_and_seek.md show, drawn again from seeded play.

``python benchmarks/tools/pictures.py`` writes ``docs/hide_and_seek_v1.png`` (v1, seed 1000,
step 44: the scripted fort-builders against the room-raiding seekers) and
``docs/hide_and_seek.png`` (v0, seed 4: the same teams, 20 steps into play with a box the
hiders locked). Each frame carries its own key (the caption band of
:mod:`envs.hide_and_seek.drawing`), so a picture reads without its caption.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from envs import hide_and_seek_v0, hide_and_seek_v1  # noqa: E402
from marl.evaluate import TeamPolicy  # noqa: E402
from marl.render import save_png  # noqa: E402
from policies.hide_and_seek.scripted import FortBuildingHiders, RaidingSeekers  # noqa: E402


def scripted(env) -> TeamPolicy:
    hiders, seekers = FortBuildingHiders(env), RaidingSeekers(env)
    return TeamPolicy({a: hiders if a.startswith("hider") else seekers for a in env.possible_agents})


def frame_at(module, seed: int, stop) -> tuple:
    """Play the scripted teams from ``seed`` until ``stop(env)``; (frame, step)."""
    env = module.parallel_env(render_mode="rgb_array")
    observations, _ = env.reset(seed=seed)
    policy = scripted(env)
    while env.agents and not stop(env):
        observations, *_ = env.step(policy.act(observations))
    return env.render(), env.step_count


def main() -> None:
    frame, step = frame_at(hide_and_seek_v1, 1000, lambda env: env.step_count == 44)
    print(save_png(frame, ROOT / "docs" / "hide_and_seek_v1.png"), "step", step)

    def into_play_with_a_lock(env) -> bool:
        return env.step_count >= env.prep_steps + 20 and "hider" in env.box_locks

    frame, step = frame_at(hide_and_seek_v0, 4, into_play_with_a_lock)
    print(save_png(frame, ROOT / "docs" / "hide_and_seek.png"), "step", step)


if __name__ == "__main__":
    main()
