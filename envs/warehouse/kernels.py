"""Compiled per-step bookkeeping and observations of ``warehouse_v0`` (numba, through :func:`marl.kernels.compiled`).

Each kernel runs over the robots of one arena or of a whole batch of arenas
(:mod:`envs.warehouse.batch`): robots ``k * group .. (k + 1) * group - 1`` are arena k's,
and ``steps[k]`` its step count. One env step of a fleet of a few robots is a few hundred numbers of
arithmetic, but done in numpy it is a hundred small calls of about a
microsecond each, several times the physics. Each kernel here does one
stage of the step in one compiled loop and gives the same numbers as its
numpy twin in :mod:`envs.warehouse.warehouse` (the reference, always
available; tests hold the two together, the observations to the rays'
rounding of about 1e-12):

- :data:`arrivals`: every robot moves to the cell its centre is in, and
  picks up or delivers on entering a station (twin: ``_arrive_numpy``);
- :data:`observations`: the whole observation array, from the ray and
  neighbour results of :mod:`marl.kernels` (twin: ``_observe_numpy``).

The env calls the :mod:`marl.kernels` kernels itself rather than from inside
these: numba's on-disk cache does not notice when a kernel *called* from
another file changes, so a cached caller would keep running the old code.
"""

from __future__ import annotations

import math

from marl.kernels import compiled

#: Station kinds in the per-cell table the arrivals kernel reads.
NO_STATION, PICKUP_STATION, DROP_STATION = 0, 1, 2


def _arrivals(positions, cells, loaded, station, steps, group, pickup_step, deliveries, picked, delivered, delivery_times, waiting):
    """Put each robot in the cell its centre is in; pick up / deliver on entering a station.

    Updates ``cells``, ``loaded``, ``pickup_step``, ``deliveries``, ``picked``
    and ``delivered`` (per robot, this step) in place; writes the pickup-to-
    delivery time of each delivery, in robot order, to ``delivery_times`` and
    returns how many there were. ``steps[i // group]``: the step count of robot i's arena;
    ``waiting[i // group]``: the parts left in its Cutting, -1 for never running out (a
    pickup takes one, in robot order; at 0 none is left).
    """
    height, width = station.shape
    count = 0
    for i in range(positions.shape[0]):
        step = steps[i // group]
        row = min(max(int(math.floor(positions[i, 1])), 0), height - 1)
        col = min(max(int(math.floor(positions[i, 0])), 0), width - 1)
        entered = row != cells[i, 0] or col != cells[i, 1]
        cells[i, 0] = row
        cells[i, 1] = col
        delivered[i] = False
        if not entered:
            continue
        kind = station[row, col]
        if loaded[i] and kind == DROP_STATION:
            loaded[i] = False
            deliveries[i] += 1
            delivered[i] = True
            delivery_times[count] = step - pickup_step[i]
            count += 1
        elif not loaded[i] and kind == PICKUP_STATION and waiting[i // group] != 0:
            if waiting[i // group] > 0:
                waiting[i // group] -= 1
            loaded[i] = True
            picked[i] += 1
            pickup_step[i] = step
    return count


def _observations(
    pos, vel, loaded, cells, nearest, scale_x, scale_y, span, path_norm, max_speed,
    static, robots, ray_range, neighbours, agent_id, group, obs,
):  # fmt: skip
    """Fill ``obs`` (n, obs_size) field by field as the warehouse docstring lays it out.

    ``static``, ``robots`` (n, n_rays) are the range-finder distances and
    ``neighbours`` (n, 3 * n_neighbours) the neighbour features, as the
    :mod:`marl.kernels` kernels computed them; the robot id (``agent_id``) is
    the index within the robot's arena of ``group`` robots.
    """
    n = pos.shape[0]
    n_rays = static.shape[1]
    n_neighbour_features = neighbours.shape[1]
    for i in range(n):
        kind = 1 if loaded[i] else 0
        target = nearest[kind, cells[i, 0], cells[i, 1]]
        obs[i, 0] = pos[i, 0] / scale_x
        obs[i, 1] = pos[i, 1] / scale_y
        obs[i, 2] = min(max(vel[i, 0] / max_speed, -2.0), 2.0)
        obs[i, 3] = min(max(vel[i, 1] / max_speed, -2.0), 2.0)
        obs[i, 4] = 1.0 if loaded[i] else 0.0
        obs[i, 5] = (target[0] - pos[i, 0]) / span
        obs[i, 6] = (target[1] - pos[i, 1]) / span
        obs[i, 7] = target[2] / path_norm
        k = 8
        for j in range(n_rays):
            obs[i, k + j] = static[i, j] / ray_range
            obs[i, k + n_rays + j] = robots[i, j] / ray_range
        k += 2 * n_rays
        for j in range(n_neighbour_features):
            obs[i, k + j] = neighbours[i, j]
        k += n_neighbour_features
        if agent_id:
            for j in range(group):
                obs[i, k + j] = 1.0 if j == i % group else 0.0


#: The compiled kernels, or None without numba.
arrivals = compiled(_arrivals)
observations = compiled(_observations)
