"""Invariants over a long random run: robots stay on free cells inside the arena; parts are conserved."""

import numpy as np

from envs import warehouse_v0


def test_ten_thousand_random_steps_on_garment_with_8_robots():
    env = warehouse_v0.parallel_env(layout="garment", n_robots=8, max_cycles=2_500)
    plan = env.plan
    rng = np.random.default_rng(2026)
    steps = most_picked = 0
    env.reset(seed=2026)
    while steps < 10_000:
        if not env.agents:
            env.reset()
        _, _, _, _, infos = env.step({a: int(rng.integers(5)) for a in env.agents})
        steps += 1
        pos = env.robot_positions
        assert np.all((pos > 0) & (pos < [plan.width, plan.height])), f"outside the arena at step {steps}"
        cells = np.floor(pos[:, ::-1]).astype(int)
        assert not plan.walls[cells[:, 0], cells[:, 1]].any(), f"centre inside a wall at step {steps}"
        # Each robot's centre lies in the cell the env says it occupies.
        assert [tuple(c) for c in cells] == env.robot_cells
        delivered = sum(info["deliveries"] for info in infos.values())
        carried = sum(env.loaded)
        assert env.parts_picked == delivered + carried
        most_picked = max(most_picked, env.parts_picked)
    assert env.kpis()["collisions"] > 0  # the fleet was busy enough to bump into things
    assert most_picked > 0  # and to pick parts up, so conservation was really checked
