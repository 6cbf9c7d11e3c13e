"""The physics floor of a warehouse vector env: its own drive targets replayed through bare Chipmunk calls.

A vector env of K warehouse arenas is run under seeded random actions while every drive
target it sets is recorded (each phase of each step: the (K*N, 2) control-body targets and
the substep count). Then fresh arenas, built as the env builds them at reset, replay those
targets with nothing but pymunk's cffi functions in a Python loop: ``cpBodySetPosition`` for
every control body and ``cpSpaceStep`` for every substep, arena by arena. That is the work no
step of this design can skip (one Pymunk space per arena, trajectories kept to the bit): the
*floor*. The replay is checked to end with the env's own positions, to the bit, so it played
the same trajectory, collisions and all (the arena's collision counters run, as in the env).

- ``floor``: set the targets and run the substeps, nothing else;
- ``floor_with_reads``: the same, plus one read of every agent's state per phase
  (:meth:`marl.arena.Arena.body_states`), which any step must make to decide arrivals;
- ``empty``: the same calls on spaces without bodies (the cost of the calls themselves).

Hide-and-seek (:func:`measure_hide_and_seek`): the same for its velocity drive. The vector env
plays seeded random moves and turns with no grab and no lock (a replay cannot rebuild the
joints the tools make) and no preparation phase (no pinned seekers), every drive velocity is
recorded, and arenas built by ``parallel_env(...).reset(seed=s + k)`` (the arena k starts from)
replay them: ``cpBodySetPosition`` of each control body to its agent's position and
``cpBodySetVelocity`` for every agent, ``cpSpaceStep`` for every substep. The env's own rate
is measured on the same actions, and on the default game (``env_default``: preparation,
pins, random grabs and locks).

Every figure is CPU time of this process (``time.process_time``), best of ``repeats``.
"""

from __future__ import annotations

import time

import numpy as np
import pymunk
from pymunk._chipmunk import lib as chipmunk

from envs import warehouse_v0
from marl.arena import Arena
from marl.batch_physics import BatchPhysics
from marl.floorplan import cell_centre


def record(kwargs: dict, arenas: int, steps: int, seed: int = 0):
    """Run ``vector_env(arenas, **kwargs)`` for ``steps`` seeded random steps, recording its drive targets.

    Returns (the vector env, the start cells of each arena, [(targets, substeps), ...] per phase,
    the env's final positions). The episode must not end inside the window (``max_cycles`` is
    raised to fit), so each arena's replay is one episode from its start.
    """
    vec = warehouse_v0.vector_env(num_envs=arenas, **{**kwargs, "max_cycles": steps + 1})
    fleet = vec.envs[0]._batch
    phases = []
    original = BatchPhysics.drive_to

    def recording(self, targets, substeps):
        phases.append((np.array(targets, dtype=np.float64), int(substeps)))
        return original(self, targets, substeps)

    fleet.physics.drive_to = recording.__get__(fleet.physics)
    vec.reset(seed=seed)
    starts = [env.robot_cells for env in vec.envs]
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, 5, (steps, vec.num_envs))
    t0 = time.process_time()
    for a in actions:
        vec.step(a)
    env_seconds = time.process_time() - t0
    final = fleet.positions.copy()
    return vec, starts, phases, final, env_seconds


def _fresh_arenas(vec, starts):
    cfg = vec.config
    arenas = []
    for cells in starts:
        arena = Arena(cfg.plan, dt=cfg.dt)
        for cell in cells:
            arena.add_agent(cell_centre(cell), cfg.agent_spec)
        arenas.append(arena)
    return arenas


def replay(vec, starts, phases, reads: bool, empty: bool = False):
    """CPU seconds of replaying ``phases`` into fresh arenas; and their final agent positions."""
    cfg = vec.config
    n = cfg.n_robots
    arenas = _fresh_arenas(vec, starts)
    keep = [pymunk.Space() for _ in starts] if empty else [arena.space for arena in arenas]  # (alive while timed)
    spaces = [space._space for space in keep]
    controls = [[c._body for c in arena.controls] for arena in arenas]
    dt = cfg.dt
    set_position, space_step = chipmunk.cpBodySetPosition, chipmunk.cpSpaceStep
    # The first substep of each arena through Space.step (pymunk checks the new bodies), untimed.
    first_targets, first_substeps = phases[0]
    for k, space in enumerate(keep):
        if not empty:
            for control, point in zip(controls[k], first_targets[k * n : (k + 1) * n].tolist()):
                set_position(control, point)
        space.step(dt)
        for _ in range(first_substeps - 1):
            space_step(spaces[k], dt)
    rows = [[targets[k * n : (k + 1) * n].tolist() for k in range(len(arenas))] for targets, _ in phases]
    t0 = time.process_time()
    for (targets, substeps), per_arena in zip(phases[1:], rows[1:]):
        for k, space in enumerate(spaces):
            for control, point in zip(controls[k], per_arena[k]):  # (empty: bodies outside the space)
                set_position(control, point)
            for _ in range(substeps):
                space_step(space, dt)
        if reads:
            for arena in arenas:
                arena.body_states()
    seconds = time.process_time() - t0
    final = None if empty else np.concatenate([arena.body_states()[0][:, :2] for arena in arenas])
    return seconds, final


def measure(kwargs: dict, arenas: int, steps: int, repeats: int = 3) -> dict:
    """Agent-steps per CPU-second of the vector env and of its floor (see the module docstring)."""
    best = {}
    for _ in range(repeats):
        vec, starts, phases, final, env_seconds = record(kwargs, arenas, steps)
        agent_steps = (steps - 1) * vec.num_envs  # the replay times every step but the first
        timed = {"vector_env_recorded": env_seconds * (steps - 1) / steps}
        for name, reads, empty in (("floor", False, False), ("floor_with_reads", True, False), ("empty", False, True)):
            seconds, replayed = replay(vec, starts, phases, reads, empty)
            if replayed is not None and not np.array_equal(replayed, final):
                raise RuntimeError(f"the {name} replay did not play the env's trajectory to the bit")
            timed[name] = seconds
        for name, seconds in timed.items():
            best[name] = max(best.get(name, 0.0), agent_steps / seconds)
        vec.close()
    return best


def measure_hide_and_seek(arenas: int, steps: int, repeats: int = 3, seed: int = 0) -> dict:
    """Agent-steps per CPU-second of ``hide_and_seek_v1.vector_env(arenas)`` and of its physics floor."""
    from envs import hide_and_seek_v1

    kwargs = {"prep_fraction": 0.0, "max_cycles": steps + 1}
    best = {}
    for _ in range(repeats):
        vec = hide_and_seek_v1.vector_env(num_envs=arenas, **kwargs)
        physics = vec._batch.physics
        drives = []
        original = BatchPhysics.drive_with_velocity

        def recording(self, velocities, substeps):
            drives.append((np.array(velocities, dtype=np.float64), int(substeps)))
            return original(self, velocities, substeps)

        physics.drive_with_velocity = recording.__get__(physics)
        vec.reset(seed=seed)
        rng = np.random.default_rng(seed)
        nvec = vec.single_action_space.nvec
        actions = rng.integers(0, nvec, (steps, vec.num_envs, len(nvec)))
        actions[..., 3:] = 0  # no grab, no lock
        t0 = time.process_time()
        for a in actions:
            vec.step(a)
        env_seconds = time.process_time() - t0
        final = np.concatenate([physics.read_states()[k, : vec.agents_per_arena, :2] for k in range(arenas)])
        default = hide_and_seek_v1.vector_env(num_envs=arenas)
        default.reset(seed=seed)
        default_actions = rng.integers(0, nvec, (steps, default.num_envs, len(nvec)))
        t0 = time.process_time()
        for a in default_actions:
            default.step(a)
        default_seconds = time.process_time() - t0
        agent_steps = steps * vec.num_envs
        timed = {"vector_env_recorded": env_seconds, "env_default": default_seconds}
        for name, empty in (("floor", False), ("empty", True)):
            seconds, replayed = _replay_velocities(hide_and_seek_v1, kwargs, arenas, seed, drives, empty)
            if replayed is not None and not np.array_equal(replayed, final):
                raise RuntimeError(f"the hide-and-seek {name} replay did not play the env's trajectory to the bit")
            timed[name] = seconds
        for name, seconds in timed.items():
            best[name] = max(best.get(name, 0.0), agent_steps / seconds)
        vec.close()
        default.close()
    return best


def _replay_velocities(module, kwargs: dict, arenas: int, seed: int, drives, empty: bool):
    """CPU seconds of replaying the recorded drive velocities into arena-k-at-reset copies; their final positions."""
    envs = [module.parallel_env(**kwargs) for _ in range(arenas)]
    for k, env in enumerate(envs):
        env.reset(seed=seed + k)
    worlds = [env.arena for env in envs]
    n = len(worlds[0].bodies)
    keep = [pymunk.Space() for _ in worlds] if empty else [arena.space for arena in worlds]
    spaces = [space._space for space in keep]
    bodies = [[b._body for b in arena.bodies] for arena in worlds]
    controls = [[c._body for c in arena.controls] for arena in worlds]
    dt = worlds[0].dt
    set_position, get_position = chipmunk.cpBodySetPosition, chipmunk.cpBodyGetPosition
    set_velocity, space_step = chipmunk.cpBodySetVelocity, chipmunk.cpSpaceStep
    first, first_substeps = drives[0]
    for k, space in enumerate(keep):  # the first step through Space.step (pymunk checks the new bodies), untimed
        for body, control, v in zip(bodies[k], controls[k], first[k * n : (k + 1) * n].tolist()):
            set_position(control, get_position(body))
            set_velocity(control, v)
        space.step(dt)
        for _ in range(first_substeps - 1):
            space_step(spaces[k], dt)
    rows = [[velocities[k * n : (k + 1) * n].tolist() for k in range(arenas)] for velocities, _ in drives[1:]]
    t0 = time.process_time()
    for (_, substeps), per_arena in zip(drives[1:], rows):
        for k, space in enumerate(spaces):
            for body, control, v in zip(bodies[k], controls[k], per_arena[k]):
                set_position(control, get_position(body))
                set_velocity(control, v)
            for _ in range(substeps):
                space_step(space, dt)
    seconds = time.process_time() - t0
    final = None if empty else np.concatenate([arena.body_states()[0][:, :2] for arena in worlds])
    return seconds * len(drives) / max(len(drives) - 1, 1), final
