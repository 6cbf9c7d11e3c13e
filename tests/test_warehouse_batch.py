"""warehouse_v0's batch task: K parts, termination at the last delivery, parts conserved, the reference."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from envs import warehouse_v0
from envs.warehouse import mdp, report
from marl.evaluate import run_episodes
from policies.warehouse.fleet_planner import FleetPlanner
from policies.warehouse.planner import NearestStationPolicy, ValueIterationPolicy


def play(env, policy, seed=0, options=None, check=None):
    observations, _ = env.reset(seed=seed, options=options)
    steps = []
    while env.agents:
        observations, rewards, terminations, truncations, infos = env.step(policy.act(observations))
        steps.append((terminations, truncations, infos))
        if check is not None:
            check(env)
    return steps


def test_the_episode_terminates_exactly_at_the_last_delivery():
    env = warehouse_v0.parallel_env(layout="garment", n_robots=4, task="batch", n_parts=7, max_cycles=1000)
    steps = play(env, NearestStationPolicy(env), seed=2)
    delivered = [sum(info["deliveries"] for info in infos.values()) for _, _, infos in steps]
    assert delivered[-1] == 7 and delivered[-2] < 7  # the last step is the one that delivered the seventh part
    for t, (terminations, truncations, _) in enumerate(steps):
        assert set(terminations.values()) == {t == len(steps) - 1}  # every robot at once, only then
        assert set(truncations.values()) == {False}
    kpis = env.kpis()
    assert kpis["makespan"] == kpis["steps"] == len(steps) < 1000
    assert kpis["parts_waiting"] == 0 and env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({agent: 0 for agent in env.possible_agents})


def test_parts_are_conserved_and_none_is_picked_once_cutting_is_empty():
    env = warehouse_v0.parallel_env(layout="garment", n_robots=8, task="batch", n_parts=10, max_cycles=400)
    carried_after_cutting_ran_empty = []

    def check(env):
        carried = sum(env.loaded)
        delivered = env.kpis()["deliveries"]
        assert env.parts_waiting + carried + delivered == 10
        assert env.parts_picked == carried + delivered
        if env.parts_waiting == 0:
            carried_after_cutting_ran_empty.append(carried)

    # Half the fleet starts loaded: those parts come out of the batch.
    play(env, NearestStationPolicy(env), seed=1, options={"loaded": [True, False] * 4}, check=check)
    assert env.kpis()["makespan"] is not None
    # The heuristic keeps sending empty robots into Cutting, but with none waiting nobody picks one up:
    # the parts carried only go down, one delivery at a time, to none.
    carried = carried_after_cutting_ran_empty
    assert len(carried) > 10 and carried[-1] == 0
    assert all(later <= earlier for earlier, later in zip(carried, carried[1:]))


def test_scarce_parts_go_to_the_lower_robot_index_in_both_kernels():
    env = warehouse_v0.parallel_env(layout=["C...M", "C...M"], n_robots=2, task="batch", n_parts=1)
    outcomes = []
    for use_compiled in (True, False):
        env.reset(seed=0, options={"start_cells": [(0, 1), (1, 1)]})
        fleet = env._batch  # the env's fleet of one
        fleet.use_compiled = use_compiled
        fleet.positions[:] = [[0.5, 0.5], [0.5, 1.5]]  # both enter Cutting in the same step
        fleet.steps[0] = 3
        fleet.arrive()
        outcomes.append((env.loaded, env.parts_waiting, env.parts_picked))
    assert outcomes[0] == outcomes[1] == ([True, False], 0, 1)


def test_max_cycles_still_truncates_an_unfinished_batch():
    env = warehouse_v0.parallel_env(layout="garment", n_robots=2, task="batch", n_parts=50, max_cycles=60)
    terminations, truncations, _ = play(env, NearestStationPolicy(env))[-1]
    assert set(terminations.values()) == {False} and set(truncations.values()) == {True}
    assert env.kpis()["makespan"] is None and env.kpis()["parts_waiting"] > 0


def test_parallel_api_on_the_batch_task():
    parallel_api_test(warehouse_v0.parallel_env(layout="tiny", n_robots=2, task="batch", n_parts=2, max_cycles=300), num_cycles=300)


def test_the_default_task_is_unchanged():
    continuing = warehouse_v0.parallel_env(layout="garment", n_robots=4, max_cycles=80)
    explicit = warehouse_v0.parallel_env(layout="garment", n_robots=4, max_cycles=80, task="continuing")
    runs = [play(env, NearestStationPolicy(env), seed=3) for env in (continuing, explicit)]
    assert runs[0] == runs[1]
    assert continuing.parts_waiting is None and "makespan" not in continuing.kpis()


def test_the_reference_and_an_exact_makespan_at_slip_0():
    kwargs = dict(layout="tiny", n_robots=1, slip=0.0, task="batch", n_parts=4, max_cycles=100)
    reference = mdp.batch_reference(kwargs)
    wmdp = mdp.extract(gamma=0.99, **{k: v for k, v in kwargs.items() if k != "n_robots"})
    cycle = mdp.delivery_cycle(wmdp, ValueIterationPolicy(warehouse_v0.parallel_env(**kwargs)).table)
    assert cycle.cycle == pytest.approx(6.0) and cycle.first_delivery == pytest.approx(5.0)
    assert reference["makespan"] == pytest.approx(4 / 1 * 6.0)
    # The robot plays it exactly: 5 steps to the first delivery, then one every 6 steps.
    for make in (ValueIterationPolicy, FleetPlanner):
        env = warehouse_v0.parallel_env(**kwargs)
        play(env, make(env))
        assert env.kpis()["makespan"] == 5 + 3 * 6
    summary = report.summarise(run_episodes(FleetPlanner, lambda: warehouse_v0.parallel_env(**kwargs), 3))
    assert summary["makespan"] == 23 and summary["makespan_se"] == 0 and summary["batches_finished"] == 1
    table = report.table({"fleet planner": summary}, {"batch_reference": reference})
    assert "| fleet planner | 23.0 ± 0.0 | 100% |" in table and "| reference (4 parts / robots x single-robot cycle) | 24.0 |" in table


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(task="batches"), r"task: must be one of \['continuing', 'batch'\], got 'batches'"),
        (dict(task="batch"), "n_parts: the batch task needs the number of parts"),
        (dict(task="batch", n_parts=0), r"n_parts: must lie in \[1, 1000000\], got 0"),
        (dict(task="batch", n_parts=2.5), r"n_parts: must be an integer"),
        (dict(n_parts=5), "n_parts: only the batch task has a number of parts"),
    ],
)
def test_bad_task_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        warehouse_v0.parallel_env(layout="tiny", n_robots=1, **kwargs)


def test_more_loaded_robots_than_parts_is_refused():
    env = warehouse_v0.parallel_env(layout="garment", n_robots=3, task="batch", n_parts=2)
    with pytest.raises(ValueError, match=r"options\['loaded'\]: 3 robots start loaded, but the batch has only n_parts=2"):
        env.reset(seed=0, options={"loaded": [True, True, True]})


def test_the_batch_task_may_start_with_every_part_on_a_robot():
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2, task="batch", n_parts=2)
    env.reset(seed=0, options={"start_cells": [(2, 0), (2, 3)], "loaded": [True, True]})
    assert env.parts_waiting == 0 and env.loaded == [True, True]
    with pytest.raises(ValueError, match=r"options\['loaded'\]: 2 robots start loaded, but the batch has only n_parts=1 parts"):
        warehouse_v0.parallel_env(layout="tiny", n_robots=2, task="batch", n_parts=1).reset(
            seed=0, options={"start_cells": [(2, 0), (2, 3)], "loaded": [True, True]})


def test_the_vector_env_ends_each_batch_arena_at_its_last_delivery():
    # tiny, slip 0, from the spawn cell: up to Cutting, along to Makeup, back, along again: two parts in 11 steps.
    vec = warehouse_v0.vector_env(num_envs=2, layout="tiny", n_robots=1, slip=0.0, task="batch", n_parts=2, max_cycles=50)
    vec.reset(seed=0)
    for t, action in enumerate([1, 1, 4, 4, 4, 3, 3, 3, 4, 4, 4], start=1):
        _, _, terminations, truncations, infos = vec.step(np.array([action, action]))
        assert terminations.tolist() == [t == 11] * 2 and not truncations.any()
    assert [info["kpis"]["makespan"] for info in infos["final_info"]] == [11, 11]
