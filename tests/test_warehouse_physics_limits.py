"""Physics settings the warehouse accepts keep robots in the arena and out of walls; the rest are refused.

Seeded repros of issue 12: with ``continuous=True`` and ``dt=0.05`` (accepted before),
``reset(seed=2)`` and seeded random velocities, a robot left the arena at step 56; at
the default dt a robot centre came within 0.094 m of a wall (radius 0.35 m) and one env
step moved a robot 2.94 m where top speed allows 1.92 m.
"""

import numpy as np
import pytest

from envs import warehouse_v0
from marl.arena import AgentSpec, thinnest_wall
from envs.warehouse.layouts import resolve as load


def wall_clearance(env) -> np.ndarray:
    """Each robot's distance from its centre to the nearest wall or boundary slab, minus its radius."""
    boxes, p = env.arena.static_boxes, env.robot_positions
    x0, y0, x1, y1 = boxes.T
    dx = np.maximum(np.maximum(x0[None] - p[:, :1], 0.0), p[:, :1] - x1[None])
    dy = np.maximum(np.maximum(y0[None] - p[:, 1:], 0.0), p[:, 1:] - y1[None])
    return np.hypot(dx, dy).min(axis=1) - env.arena.radii


def random_velocity_run(dt, seed, steps, n_robots=4):
    """Yield (env, positions before, positions after) for each step of seeded random velocities."""
    env = warehouse_v0.parallel_env(layout="garment", n_robots=n_robots, continuous=True, dt=dt)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        before = env.robot_positions
        # Half the commands flat out along a diagonal (the longest a Box(-1, 1) action can be).
        env.step({a: rng.choice([-1.0, 1.0], 2) if rng.random() < 0.5 else rng.uniform(-1, 1, 2) for a in env.agents})
        yield env, before, env.robot_positions


def test_the_setting_that_let_a_robot_leave_the_arena_is_refused_naming_the_limit():
    with pytest.raises(ValueError, match=r"dt: a robot at top speed \(4 m/s\) would travel 0\.2 m per substep, more than "
                                         r"0\.175 m \(half the radius 0\.35 m\).*dt must be <= 0\.04375 here, got 0\.05"):
        warehouse_v0.parallel_env(continuous=True, dt=0.05)
    with pytest.raises(ValueError, match=r"dt: .*got 0\.1"):
        warehouse_v0.parallel_env(dt=0.1)  # the old upper end of the range, discrete too


def test_the_default_dt_is_well_inside_the_limit():
    env = warehouse_v0.parallel_env()
    spec, wall = AgentSpec(), thinnest_wall(load("garment"))
    assert wall == 1.0
    travel = spec.max_speed * env.config.dt
    assert travel <= 0.75 * 0.5 * spec.radius  # at most three quarters of the limit


@pytest.mark.parametrize("dt", [0.04375, 0.03])
@pytest.mark.parametrize("seed", [2, 5])
def test_continuous_robots_stay_in_the_arena_and_out_of_walls(dt, seed):
    # seed 2 is the repro (it left the arena at step 56 with dt=0.05); 0.04375 is the largest dt accepted.
    worst = np.inf
    for env, _, _ in random_velocity_run(dt, seed, 200, n_robots=8):
        p = env.robot_positions
        assert np.all((p > 0) & (p < [env.plan.width, env.plan.height])), "a robot left the arena"
        worst = min(worst, wall_clearance(env).min())
    assert worst > -0.5 * AgentSpec().radius  # at most half a robot sunk into a wall at a step's end


def test_one_continuous_step_moves_a_robot_no_further_than_top_speed_allows():
    env = warehouse_v0.parallel_env(continuous=True)
    reach = AgentSpec().max_speed * env.config.step_seconds  # 1.92 m at the defaults
    longest = max(np.hypot(*(after - before).T).max() for _, before, after in random_velocity_run(0.03, 2, 200, n_robots=8))
    assert reach * 0.95 < longest <= reach * 1.03  # flat out reaches top speed; pushes add little


def test_a_diagonal_command_moves_at_top_speed_not_faster():
    env = warehouse_v0.parallel_env(layout=["C.........", "..........", "..........", "R........M"], n_robots=1, continuous=True)
    env.reset(seed=0)
    start = env.robot_positions[0]
    env.step({"robot_0": np.array([1.0, -1.0])})  # north-east, sqrt(2) of top speed if not shortened
    moved = env.robot_positions[0] - start
    reach = AgentSpec().max_speed * env.config.step_seconds
    assert 0.9 * reach <= np.hypot(*moved) <= reach  # (from rest: the first substep gets it going)
    assert moved[0] == pytest.approx(-moved[1], rel=0.02)
