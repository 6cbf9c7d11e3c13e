"""envs.warehouse.fleet.WarehouseFleet on hand-made cases: its tables and counters (values, dtypes),
arrivals in several arenas at once, observations written only where asked (clipped velocities, the
nearest station of the robot's own part of a plan), the numpy path where the compiled kernels are
missing, a vector env of a single arena, and a move ending exactly arrival_tolerance short.

The kernel and its numpy twin are compared on whole episodes in test_warehouse_kernels.py; here the
answers are worked out by hand, on both paths."""

import numpy as np
import pytest

from envs import warehouse_v0
from envs.warehouse import kernels as step_kernels
from envs.warehouse.fleet import WarehouseFleet
from marl import kernels
from marl.arena import Arena
from marl.floorplan import cell_centre
from policies.warehouse.planner import NearestStationPolicy

PATHS = [pytest.param(True, id="compiled"), pytest.param(False, id="numpy")]

#: Two halves no path joins, each with its own pickup (C) and drop (M): every free cell reaches one of each.
HALVES = ["C.M", "###", "M.C"]


CONFIGS = {
    "neighbours last": dict(layout="garment", n_robots=5, n_neighbours=3),
    "ids after neighbours": dict(layout="garment", n_robots=5, n_neighbours=3, agent_id=True, n_rays=4),
}


def started_fleet(config, starts, use_compiled):
    """A fleet of len(starts) arenas, arena k started on the cells ``starts[k]`` (empty robots, the
    continuing task), as an env's reset starts it but with nothing observed yet."""
    fleet = WarehouseFleet(config, len(starts))
    fleet.use_compiled = use_compiled
    for k, cells in enumerate(starts):
        arena = Arena(config.plan, dt=config.dt)
        for cell in cells:
            arena.add_agent(cell_centre(cell), config.agent_spec)
        fleet.start(k, arena, cells, [False] * len(cells), -1, np.random.default_rng(k))
    return fleet


def guarded(rows: int, size: int, extra: int) -> np.ndarray:
    """An observation buffer of ``rows`` rows followed by ``extra`` guard rows, all -7."""
    return np.full((rows + extra, size), -7.0, dtype=np.float32)


@pytest.mark.parametrize("use_compiled", PATHS)
@pytest.mark.parametrize("name", CONFIGS)
def test_observe_writes_only_the_rows_of_out(name, use_compiled):
    """``observe(out, k)`` fills out's N rows with arena k's observations (those of a fleet of one in the
    same state) and writes nothing past them (out is often a view of a bigger array); ``observe(out)``
    fills all K*N rows. The robot id field is the identity. (Run before any env observes: a kernel
    writing past an array's end corrupts the heap.)"""
    env = warehouse_v0.parallel_env(**CONFIGS[name])
    config, K, N, size = env.config, 3, env.config.n_robots, env.obs_size
    free = config.plan.free_cells
    starts = [free[7 * k : 7 * k + N] for k in range(K)]
    alone = []
    for cells in starts:
        buffer = guarded(N, size, K * N)
        started_fleet(config, [cells], use_compiled).observe(buffer[:N])
        assert (buffer[N:] == -7.0).all()
        alone.append(buffer[:N].copy())
    fleet = started_fleet(config, starts, use_compiled)
    for k in range(K):
        buffer = guarded(N, size, K * N)
        fleet.observe(buffer[:N], k)
        assert (buffer[N:] == -7.0).all()
        np.testing.assert_array_equal(buffer[:N], alone[k])
    buffer = guarded(K * N, size, N)
    fleet.observe(buffer[: K * N])
    assert (buffer[K * N :] == -7.0).all()
    np.testing.assert_array_equal(buffer[: K * N], np.concatenate(alone))
    assert len({tuple(row) for row in buffer[: K * N, :2]}) == K * N  # (K*N robots in K*N places)
    if config.agent_id:
        ids = env.observation_layout.slice("robot_id")
        np.testing.assert_array_equal(buffer[: K * N, ids], np.tile(np.eye(N), (K, 1)))


def test_a_new_fleet_holds_integer_counters_and_no_arena_has_started():
    """Counters and tables the kernels read are int64 (bools for loads); before any start every arena's
    Cutting is -1 (never runs out), no step taken, no makespan."""
    config = warehouse_v0.parallel_env(layout="garment", n_robots=4, task="batch", n_parts=6).config
    fleet = WarehouseFleet(config, 3)
    for name in ("cells", "pickup_step", "deliveries", "picked", "collisions", "collisions_begun", "steps", "waiting", "station"):
        assert getattr(fleet, name).dtype == np.int64, name
    assert fleet.loaded.dtype == np.bool_
    assert fleet.scale_xy.dtype == np.float64 and fleet.scale_xy.tolist() == [config.plan.width, config.plan.height]
    assert fleet.steps.tolist() == [0, 0, 0] and fleet.waiting.tolist() == [-1, -1, -1]
    assert fleet.makespan == [None, None, None] and fleet.delivery_times == [[], [], []]
    assert fleet.collisions.shape == fleet.cells.shape[:1] == (12,)


@pytest.mark.parametrize("use_compiled", PATHS)
def test_infos_and_kpis_count_in_python_ints(use_compiled):
    """Every info value and every counting KPI is a Python int or bool (TorchRL builds its spec from the
    reset's infos), on a batch episode with collisions and deliveries."""
    env = warehouse_v0.parallel_env(layout="garment", n_robots=8, task="batch", n_parts=6, max_cycles=60)
    env.use_compiled = use_compiled
    rng = np.random.default_rng(0)
    _, infos = env.reset(seed=1)
    seen = [infos]
    while env.agents:
        seen.append(env.step({a: int(rng.integers(5)) for a in env.agents})[4])
    for infos in seen:
        for info in infos.values():
            assert [type(info[key]) for key in ("deliveries", "collisions", "loaded", "cell_row", "cell_col")] == [int, int, bool, int, int]
    kpis = env.kpis()
    assert kpis["collisions"] > 0
    for key in ("deliveries", "collisions", "steps", "parts_waiting"):
        assert type(kpis[key]) is int, key
    assert type(env.parts_waiting) is int and type(env.parts_picked) is int


@pytest.mark.parametrize("use_compiled", PATHS)
def test_arrivals_in_three_arenas_at_once_go_to_each_arenas_own_delivery_times(use_compiled):
    """Arenas 0, 1 and 2 of one fleet deliver 1, 2 and 1 parts in the same step, each at its own step
    count: each arena's delivery times are its own (Python ints), and arrive() says who delivered (bools)."""
    envs = [warehouse_v0.parallel_env(layout=["C...M", "....."], n_robots=2) for _ in range(3)]
    fleet = WarehouseFleet.join(envs)
    fleet.use_compiled = use_compiled
    for k, env in enumerate(envs):
        env.reset(seed=k, options={"start_cells": [(0, 3), (1, 3)], "loaded": [True, True]})
    fleet.steps[:] = [5, 7, 9]
    fleet.pickup_step[:] = [0, 0, 1, 3, 0, 2]  # (robots that start loaded count from 0; these as if picked later)
    makeup, stay = (4.5, 0.5), (3.5, 1.5)  # the drop cell (0, 4); the second robot's own cell (1, 3)
    fleet.positions[:] = [makeup, stay, makeup, makeup, (3.5, 0.5), makeup]  # arena 2's first robot: same cell
    delivered = fleet.arrive()
    assert delivered.dtype == np.bool_ and delivered.tolist() == [True, False, True, True, False, True]
    times = [env.delivery_times for env in envs]
    assert times == [[5], [6, 4], [7]]
    assert all(type(t) is int for arena in times for t in arena)
    assert [env.kpis()["deliveries"] for env in envs] == [1, 2, 1]
    assert [env.loaded for env in envs] == [[False, True], [False, False], [True, False]]
    assert [env.kpis()["worst_delivery_time"] for env in envs] == [5, 6, 7]


@pytest.mark.parametrize("use_compiled", PATHS)
def test_velocities_beyond_twice_top_speed_are_clipped_to_the_observation_space(use_compiled):
    """A robot shoved faster than top speed reads at most +-2 (the space's bounds) per axis; others as they are."""
    env = warehouse_v0.parallel_env(layout="garment", n_robots=4)
    fleet = WarehouseFleet.join([env])
    fleet.use_compiled = use_compiled
    env.reset(seed=0)
    top = env.config.agent_spec.max_speed
    fleet.velocities[:] = np.array([[10.0, -10.0], [-2.5, 2.5], [1.5, -1.5], [-2.0, 2.0]]) * top
    obs = np.empty((4, env.obs_size), dtype=np.float32)
    fleet.observe(obs, 0)
    velocity = obs[:, env.observation_layout.slice("velocity")]
    np.testing.assert_array_equal(velocity, [[2.0, -2.0], [-2.0, 2.0], [1.5, -1.5], [-2.0, 2.0]])
    assert all(env.observation_space("robot_0").contains(row) for row in obs)


def expected_nearest() -> np.ndarray:
    """HALVES' nearest-station table by hand: (x, y, path length) of the nearest pickup [0] and drop [1]
    of the robot's own half (walls: zeros)."""
    table = np.zeros((2, 3, 3, 3))
    for c in range(3):
        table[0, 0, c] = (0.5, 0.5, c)  # pickup (0, 0)
        table[1, 0, c] = (2.5, 0.5, 2 - c)  # drop (0, 2)
        table[0, 2, c] = (2.5, 2.5, 2 - c)  # pickup (2, 2)
        table[1, 2, c] = (0.5, 2.5, c)  # drop (2, 0)
    return table


def test_the_nearest_station_table_looks_only_at_stations_the_cell_reaches():
    """One table per station kind (pickup, drop); a cell's nearest station is one it can reach, its own
    cell when it is one (path 0), never a station of the other half."""
    fleet = WarehouseFleet(warehouse_v0.parallel_env(layout=HALVES, n_robots=2).config)
    assert fleet.nearest.shape == (2, 3, 3, 3)
    np.testing.assert_array_equal(fleet.nearest, expected_nearest())
    assert fleet.station.tolist() == [[1, 0, 2], [0, 0, 0], [2, 0, 1]]  # pickup 1, drop 2, else 0


@pytest.mark.parametrize("use_compiled", PATHS)
def test_the_target_fields_point_at_the_stations_of_the_robots_own_half(use_compiled):
    """At reset on HALVES (span 3, 9 cells): an empty robot on the lower pickup (2, 2) is at its target
    (path 0); an empty one on (2, 1) is one cell west of it; loaded on (2, 1), one cell east of the
    lower drop; loaded on the upper drop (0, 2), at its target."""
    env = warehouse_v0.parallel_env(layout=HALVES, n_robots=4)
    env.use_compiled = use_compiled
    obs, _ = env.reset(seed=0, options={"start_cells": [(2, 2), (2, 1), (0, 1), (0, 2)], "loaded": [False, False, True, True]})
    layout = env.observation_layout
    vectors = [obs[a][layout.slice("target_vector")].tolist() for a in env.agents]
    paths = [obs[a][layout.slice("target_path")].tolist() for a in env.agents]
    # robot 2 is loaded on (0, 1): the upper drop (0, 2) is one cell east.
    np.testing.assert_allclose(vectors, [[0, 0], [1 / 3, 0], [1 / 3, 0], [0, 0]], atol=1e-7)
    np.testing.assert_allclose(paths, [[0], [1 / 9], [1 / 9], [0]], atol=1e-7)
    obs, _ = env.reset(seed=0, options={"start_cells": [(2, 2), (2, 1), (2, 0), (0, 0)], "loaded": [True, True, True, False]})
    obs = np.stack([obs[a] for a in env.agents])  # loaded: the lower drop (2, 0) is west; the upper pickup is underfoot
    np.testing.assert_allclose(obs[:, layout.slice("target_vector")], [[-2 / 3, 0], [-1 / 3, 0], [0, 0], [0, 0]], atol=1e-7)
    np.testing.assert_allclose(obs[:, layout.slice("target_path")], [[2 / 9], [1 / 9], [0], [0]], atol=1e-7)


def play(vec, steps: int, seed: int = 0):
    """``steps`` steps of each arena's nearest-station heuristic with a fifth of the moves random:
    every observation, reward, termination and truncation."""
    rng = np.random.default_rng(seed)
    heuristics = [NearestStationPolicy(env) for env in vec.envs]
    obs, _ = vec.reset(seed=seed)
    trace = [obs]
    for _ in range(steps):
        planned = [h.act(env.possible_agents) for h, env in zip(heuristics, vec.envs)]
        actions = [int(rng.integers(5)) if rng.random() < 0.2 else plan[a] for plan in planned for a in plan]
        obs, rewards, terminated, truncated, _ = vec.step(np.array(actions))
        trace += [obs, rewards, terminated.astype(float), truncated.astype(float)]
    return trace


def test_a_vector_env_of_one_arena_plays_the_parallel_env():
    """vector_env(num_envs=1) steps its fleet of one as a whole (observe with no arena named): the parallel
    env's episode from the same seed and actions, to the bit."""
    kwargs = dict(layout="garment", n_robots=4, max_cycles=30)
    vec = warehouse_v0.vector_env(num_envs=1, **kwargs)
    env = warehouse_v0.parallel_env(**kwargs)
    rng = np.random.default_rng(4)
    obs, _ = vec.reset(seed=3)
    first, _ = env.reset(seed=3)
    assert obs.tobytes() == np.stack([first[a] for a in env.possible_agents]).tobytes()
    for _ in range(30):
        actions = rng.integers(5, size=4)
        obs, rewards, terminated, truncated, _ = vec.step(actions)
        out = env.step({a: int(u) for a, u in zip(env.possible_agents, actions)})
        if not env.agents:
            break  # (the vector env has reset the arena: its observation is the next episode's)
        assert obs.tobytes() == np.stack([out[0][a] for a in env.possible_agents]).tobytes()
        assert rewards.tolist() == [out[1][a] for a in env.possible_agents]
    assert truncated.all() and not terminated.any()


def test_a_vector_env_plays_the_same_on_the_numpy_path():
    """Three arenas of the batch task (parts run out) stepped through the numpy twins give the compiled
    kernels' observations (to the rays' rounding), rewards, ends and KPIs."""
    kwargs = dict(layout="garment", n_robots=6, task="batch", n_parts=4, max_cycles=80, n_neighbours=2)
    runs = {}
    for use_compiled in (True, False):
        vec = warehouse_v0.vector_env(num_envs=3, **kwargs)
        vec.envs[0].use_compiled = use_compiled  # (the fleet's switch: every arena's)
        assert all(env.use_compiled is use_compiled for env in vec.envs)
        runs[use_compiled] = (play(vec, 60, seed=2), [env.kpis() for env in vec.envs], [env.delivery_times for env in vec.envs])
    (fast, fast_kpis, fast_times), (reference, reference_kpis, reference_times) = runs[True], runs[False]
    assert fast_kpis == reference_kpis and fast_times == reference_times
    assert sum(k["deliveries"] for k in fast_kpis) > 0 and min(k["parts_waiting"] for k in fast_kpis) < 4
    for a, b in zip(fast, reference):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)


def test_without_the_compiled_kernels_use_compiled_false_needs_none_of_them(monkeypatch):
    """Where numba cannot be imported the kernels are None; an env switched to the numpy path then plays
    the episode the kernels play (in process: test_warehouse_kernels runs it in a fresh interpreter)."""
    kwargs = dict(layout="garment", n_robots=4, max_cycles=40, n_neighbours=2)

    def episode(use_compiled):
        env = warehouse_v0.parallel_env(**kwargs)
        env.use_compiled = use_compiled
        trace = [env.reset(seed=2)[0]]
        while env.agents:
            out = env.step({a: (i + env.kpis()["steps"]) % 5 for i, a in enumerate(env.agents)})
            trace.append(out[0])
            trace.append(out[1])
        return trace, env.kpis(), env.robot_cells

    compiled, compiled_kpis, compiled_cells = episode(True)
    for module, name in ((step_kernels, "arrivals"), (step_kernels, "observations"), (kernels, "cast_fans"),
                         (kernels, "nearest_neighbours_groups")):  # fmt: skip
        monkeypatch.setattr(module, name, None)  # as if numba could not be imported
    reference, kpis, cells = episode(False)
    assert kpis == compiled_kpis and cells == compiled_cells
    for a, b in zip(compiled, reference):
        for agent in a:
            np.testing.assert_allclose(a[agent], b[agent], rtol=0, atol=1e-6)


def test_a_move_that_ends_exactly_the_tolerance_short_of_its_cell_is_not_made():
    """A move counts when the robot gets *closer* than arrival_tolerance to the target cell's centre.
    Six move substeps at top speed (5 x 0.12 m after the first) leave a robot heading east 0.4 m short
    (measured with no settle substeps, so it stays where the move phase left it); with the tolerance
    exactly that miss it settles back on the cell it left, a hair more and it arrives."""
    kwargs = dict(layout=["C...M"], n_robots=1, slip=0.0, move_substeps=6)
    start = {"start_cells": [(0, 1)]}
    probe = warehouse_v0.parallel_env(settle_substeps=0, **kwargs)
    probe.reset(seed=0, options=start)
    probe.step({"robot_0": 4})
    miss = probe.robot_positions - [[2.5, 0.5]]
    d = float(np.einsum("ij,ij->i", miss, miss)[0])
    assert d == pytest.approx(0.16, abs=1e-9)
    exact = [t for t in (np.sqrt(d), *np.nextafter(np.sqrt(d), [0.0, 1.0])) if float(t) ** 2 == d]
    assert exact, "no tolerance squares to the miss exactly"
    tolerance = float(exact[0])
    cells = []
    for t in (tolerance, float(np.nextafter(tolerance, 1.0))):
        env = warehouse_v0.parallel_env(arrival_tolerance=t, **kwargs)
        env.reset(seed=0, options=start)
        env.step({"robot_0": 4})
        cells.append(env.robot_cells)
    assert cells == [[(0, 1)], [(0, 2)]]
