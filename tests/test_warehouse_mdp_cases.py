"""envs.warehouse.mdp on small plans worked by hand: the config it is built from, the discount it
accepts, its value grids, delivery cycles of hand-written policies (states the policy never visits,
two drop stations, a periodic chain of delivery locations), the delivery-rate MDP, and the upper and
batch references with slip, another discount and the env's other kwargs. All fast (no simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from envs.warehouse.config import WarehouseConfig
from envs.warehouse.mdp import (batch_reference, best_delivery_cycle, delivery_cycle, delivery_rate_mdp, extract,
                                upper_reference)
from marl import motion
from marl.mdp import value_iteration

STAY, NORTH, SOUTH, WEST, EAST = (int(a) for a in motion.Action)


def policy_of(wmdp, moves: dict) -> np.ndarray:
    """A deterministic policy: ``moves[(cell, loaded)]`` there, "stay" everywhere else."""
    policy = np.full(wmdp.mdp.n_states, STAY, dtype=np.int64)
    for (cell, loaded), action in moves.items():
        policy[wmdp.state(cell, loaded)] = action
    return policy


def next_states(wmdp, cell, loaded, action) -> dict:
    P = wmdp.mdp.P
    r = wmdp.state(cell, loaded) * wmdp.mdp.n_actions + action
    return {wmdp.label(int(s)): float(p) for s, p in zip(P.indices[P.indptr[r]:P.indptr[r + 1]],
                                                          P.data[P.indptr[r]:P.indptr[r + 1]])}


# --- what the MDP is built from --------------------------------------------------------------------


def test_the_config_is_one_robots_and_keyword_overrides_win():
    assert extract(layout="tiny").config == WarehouseConfig(layout="tiny", n_robots=1)
    base = WarehouseConfig(layout="tiny", n_robots=3, slip=0.2)
    assert extract(base).config is base
    wmdp = extract(base, slip=0.0)  # the keyword replaces the config's field, the rest is kept
    assert wmdp.config == WarehouseConfig(layout="tiny", n_robots=3, slip=0.0)
    assert next_states(wmdp, (2, 0), False, NORTH) == {((1, 0), False): 1.0}
    assert next_states(extract(base), (2, 0), False, NORTH) == pytest.approx(
        {((1, 0), False): 0.6, ((2, 0), False): 0.2, ((2, 1), False): 0.2})


def test_gamma_zero_is_a_myopic_mdp_and_non_numbers_are_refused():
    myopic = extract(layout="tiny", gamma=0.0)  # [0, 1): 0 is allowed
    np.testing.assert_allclose(value_iteration(myopic.mdp).V, myopic.mdp.R.max(axis=1), atol=1e-12)
    for bad in (False, True, "0.5", None):
        with pytest.raises(ValueError, match=r"^gamma: "):
            extract(layout="tiny", gamma=bad)


def test_errors_name_the_argument_and_the_fix():
    with pytest.raises(ValueError, match=r"^continuous: .*extract a config with continuous=False"):
        extract(layout="tiny", continuous=True)
    tiny = extract(layout="tiny")
    with pytest.raises(ValueError, match=r"^policy: from some state it visits, the policy never delivers a part$"):
        delivery_cycle(tiny, np.zeros(tiny.mdp.n_states, dtype=np.int64))


def test_grids_lay_the_values_out_on_the_plan():
    tiny = extract(layout="tiny")  # C..M / .#.. / R...
    empty, loaded = tiny.grids(list(range(tiny.mdp.n_states)))  # any sequence of numbers
    assert empty.shape == loaded.shape == (3, 4) and empty.dtype == loaded.dtype == np.float64
    for i, cell in enumerate(tiny.cells):
        assert empty[cell] == tiny.state(cell, False) == 2 * i
        assert loaded[cell] == tiny.state(cell, True) == 2 * i + 1
    assert np.isnan(empty[1, 1]) and np.isnan(loaded[1, 1])  # the shelf
    assert np.isnan(empty).sum() == np.isnan(loaded).sum() == 1


# --- delivery cycles of hand-written policies ------------------------------------------------------

# R.CM.   a corridor with walls below; its dead end (0,4)/(1,4) is off the policy's route
# ####.


def corridor():
    wmdp = extract(layout=["R.CM.", "####."], slip=0.1)
    route = {((0, 0), False): EAST, ((0, 1), False): EAST, ((0, 2), True): EAST, ((0, 3), False): WEST}
    # Off the route: from (0,4) west reaches the Makeup cell (0.8) or slips south into (1,4) (0.1),
    # where the policy stays for ever and never delivers.
    off_route = {((0, 4), False): WEST}
    return wmdp, policy_of(wmdp, route | off_route)


def test_the_cycle_counts_only_the_states_the_policy_visits():
    wmdp, policy = corridor()
    # On the route every slip hits the edge or a wall: each move takes 1 / 0.8 = 1.25 steps.
    assert next_states(wmdp, (0, 4), False, WEST) == pytest.approx(
        {((0, 3), False): 0.8, ((0, 4), False): 0.1, ((1, 4), False): 0.1})
    cycle = delivery_cycle(wmdp, policy)
    assert cycle.first_delivery == pytest.approx(3 * 1.25, abs=1e-12)  # R -> . -> C (pick) -> M
    assert cycle.cycle == pytest.approx(2 * 1.25, abs=1e-12)  # M -> C -> M
    from_pickup = delivery_cycle(wmdp, policy, start=wmdp.state((0, 2), True))
    assert from_pickup.first_delivery == pytest.approx(1.25, abs=1e-12) and from_pickup.cycle == pytest.approx(2.5)
    # Started in the dead end, the policy visits (1,4), where it never delivers.
    with pytest.raises(ValueError, match=r"^policy: "):
        delivery_cycle(wmdp, policy, start=wmdp.state((0, 4), False))


def test_two_drop_stations_with_slip():
    # M.   a loaded robot on C heading north delivers at M (0,0) with 0.8 and slips east into
    # CM   the other M (1,1) with 0.1: the chain of delivery locations has the law (8/9, 1/9).
    wmdp = extract(layout=["M.", "CM"], slip=0.1)
    policy = policy_of(wmdp, {((0, 0), False): SOUTH, ((0, 1), False): WEST, ((1, 0), True): NORTH,
                              ((1, 1), False): NORTH})
    # Steps to the next delivery: z from C loaded, x / y / w from (0,0) / (0,1) / (1,1) empty.
    z = 1 / 0.9
    A = np.array([[0.9, -0.1, 0.0], [-0.8, 0.9, -0.1], [0.0, -0.8, 0.9]])  # unknowns x, y, w
    x, y, w = np.linalg.solve(A, [1 + 0.8 * z, 1.0, 1 + 0.1 * z])
    assert abs(x - w) > 0.1  # the two landings differ, so their weights matter
    cycle = delivery_cycle(wmdp, policy)
    assert wmdp.label(wmdp.start_state) == ((0, 0), False)  # no R: the first free cell
    assert cycle.first_delivery == pytest.approx(x, abs=1e-12)
    assert cycle.cycle == pytest.approx(8 / 9 * x + 1 / 9 * w, abs=1e-12)


def test_a_periodic_chain_of_delivery_locations():
    # MC.   without slip the policy runs clockwise round the shelf: M (0,0) -> C (0,1) -> M (1,2)
    # .#M   in 3 steps, M (1,2) -> C (2,0) -> M (0,0) in 5; the deliveries alternate between the two
    # C..   Makeup cells (period 2), so the long-run cycle is the mean (3 + 5) / 2 = 4.
    wmdp = extract(layout=["MC.", ".#M", "C.."], slip=0.0)
    policy = policy_of(wmdp, {((0, 0), False): EAST, ((0, 1), True): EAST, ((0, 2), True): SOUTH,
                              ((1, 2), False): SOUTH, ((2, 2), False): WEST, ((2, 1), False): WEST,
                              ((2, 0), True): NORTH, ((1, 0), True): NORTH})
    cycle = delivery_cycle(wmdp, policy)
    assert cycle.first_delivery == pytest.approx(3.0, abs=1e-12)
    assert cycle.cycle == pytest.approx(4.0, abs=1e-9)


# --- the delivery rate ------------------------------------------------------------------------------


def test_the_delivery_rate_mdp_rewards_the_probability_of_a_delivery():
    tiny = extract(layout="tiny")  # C..M / .#.. / R...: M (0,3) is entered from (0,2) and (1,3)
    rate = delivery_rate_mdp(tiny)
    assert rate.shape == tiny.mdp.shape and rate.gamma == tiny.mdp.gamma
    assert rate.state_labels == tiny.mdp.state_labels and rate.action_labels == tiny.mdp.action_labels
    got = {(tiny.label(s), a): float(rate.R[s, a]) for s, a in zip(*np.nonzero(rate.R))}
    assert got == pytest.approx({
        (((0, 2), True), EAST): 0.8, (((0, 2), True), NORTH): 0.1, (((0, 2), True), SOUTH): 0.1,
        (((1, 3), True), NORTH): 0.8, (((1, 3), True), WEST): 0.1, (((1, 3), True), EAST): 0.1,
    })


def test_a_coarse_best_cycle_has_no_upper_end():
    tiny = extract(layout="tiny")
    exact = best_delivery_cycle(tiny).cycle
    coarse = best_delivery_cycle(tiny, tol=1.0)  # one sweep: the gain's lower bound is not above 0
    g, b = coarse.result.gain, coarse.result.error_bound
    assert g <= b and coarse.cycle == pytest.approx(1.0 / g)
    assert coarse.cycle_range == (pytest.approx(1.0 / (g + b)), float("inf"))
    assert coarse.cycle_range[0] <= exact


# --- the upper and batch references ------------------------------------------------------------------


def test_the_upper_reference_with_slip_counts_delivery_probabilities():
    # R C M with slip 0.1: every slip hits the plan's edge, so each move succeeds with 0.8.
    # Step 2 delivers with 0.8 * 0.8; step 3 with 0.8 * (2 * 0.8 * 0.2) (one of the first two moves failed).
    got = [upper_reference({"layout": ["RCM"], "n_robots": 1, "max_cycles": m, "slip": 0.1}, gamma=0.95)
           for m in (1, 2, 3)]
    assert [r["deliveries_per_episode"] for r in got] == pytest.approx([0.0, 0.64, 0.64 + 0.256], abs=1e-12)
    assert set(got[0]) == {"deliveries_per_episode", "single_robot_deliveries_per_episode", "single_robot_cycle_steps",
                           "single_robot_first_delivery_steps", "mean_delivery_time", "gamma"}
    assert got[0]["mean_delivery_time"] is None and got[0]["gamma"] == 0.95
    assert got[0]["single_robot_first_delivery_steps"] == pytest.approx(2.5) == got[0]["single_robot_cycle_steps"]


def test_the_references_use_the_given_discounts_optimal_policy():
    kwargs = {"layout": "tiny", "n_robots": 2, "slip": 0.2, "max_cycles": 100}
    wmdp = extract(layout="tiny", slip=0.2, gamma=0.9)
    at_09 = delivery_cycle(wmdp, value_iteration(wmdp.mdp, tol=1e-10).policy).cycle
    upper = upper_reference(kwargs, gamma=0.9)
    assert upper["single_robot_cycle_steps"] == pytest.approx(at_09, abs=1e-9) and upper["gamma"] == 0.9
    assert abs(upper_reference(kwargs)["single_robot_cycle_steps"] - at_09) > 0.1  # gamma 0.99: another policy
    batch = batch_reference(kwargs | {"task": "batch", "n_parts": 10}, gamma=0.9)
    assert batch["single_robot_cycle_steps"] == pytest.approx(at_09, abs=1e-9) and batch["gamma"] == 0.9
    assert batch["makespan"] == pytest.approx(10 / 2 * at_09, abs=1e-9)
    assert batch["single_robot_first_delivery_steps"] == pytest.approx(upper["single_robot_first_delivery_steps"])


def test_the_batch_reference_shares_the_parts_among_the_robots():
    # tiny without slip: 5 steps to the first delivery, then one every 6.
    kwargs = {"layout": "tiny", "slip": 0.0, "task": "batch", "n_parts": 12}
    three = batch_reference(kwargs | {"n_robots": 3})
    assert three == pytest.approx({"makespan": 12 / 3 * 6.0, "n_parts": 12, "single_robot_cycle_steps": 6.0,
                                   "single_robot_first_delivery_steps": 5.0, "gamma": 0.99})
    assert batch_reference(kwargs)["makespan"] == pytest.approx(12 / 4 * 6.0)  # the env's default fleet: 4


def test_the_upper_reference_ignores_how_the_env_is_shown_and_the_fleet_only_scales(monkeypatch):
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(name, raising=False)  # no window could open: the reference never renders
    kwargs = {"layout": ["RCM"], "max_cycles": 4, "slip": 0.0}
    one = upper_reference(kwargs | {"n_robots": 1})["deliveries_per_episode"]
    assert one == pytest.approx(2.0)
    assert upper_reference(kwargs | {"n_robots": 1, "render_mode": "human"})["deliveries_per_episode"] == pytest.approx(one)
    # robots x one robot, congestion ignored: even more robots than the plan has cells
    assert upper_reference(kwargs | {"n_robots": 5})["deliveries_per_episode"] == pytest.approx(5 * one)
