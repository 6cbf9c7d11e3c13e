"""The compiled observation of hide-and-seek (numba, through :func:`marl.kernels.compiled`).

:data:`observations` fills every agent's observation vector for K arenas in one loop
(one arena: K = 1), from the state the env keeps and the senses of
:data:`marl.kernels.sense_arenas`. Its numpy twin is
:meth:`envs.hide_and_seek.observations.Observer.observe_arenas` (the reference, always
available, and the path without numba): a couple of dozen numpy calls on arrays of a few
hundred numbers, where the loop is a few microseconds. The arithmetic is the twin's,
operation for operation: products in the same order, unseen slots multiplied by 0.0 (so
a negative offset gives -0.0, as numpy does), the clip to the space's bounds as numpy's
(``nan`` kept, a bound taken only when strictly beyond it) and one rounding to float32 at
the end, so the two agree to the bit (``tests/test_vector_env.py``, the v0 replay hash).
"""

from __future__ import annotations

import math

import numpy as np

from marl.kernels import compiled


def _observations(step_counts, prep_steps, max_cycles, agent_state, headings, holding, lock_pressed, sees_agents,
                  sees_boxes, box_state, lock_team, rays, is_hider, scale_x, scale_y, span_scale, speed_scale,
                  ray_scale, symmetry, agents_at, boxes_at, rays_at, low, high, out):  # fmt: skip
    """Write the (K*N, size) float32 observations of K arenas into ``out``.

    ``agent_state`` (K*N, 5) and ``box_state`` (K*B, 5) rows are x, y, vx, vy, angle;
    ``sees_agents`` (K*N, N) and ``sees_boxes`` (K*N, B) are each arena's own; ``agents_at``,
    ``boxes_at``, ``rays_at`` where the slot blocks start (the layout of
    :func:`envs.hide_and_seek.observations.observation_layout`).
    """
    n_arenas = step_counts.shape[0]
    n = headings.shape[0] // n_arenas
    nb = box_state.shape[0] // n_arenas
    n_rays = rays.shape[1]
    size = out.shape[1]
    row = np.empty(size)
    scales = np.empty(4)
    scales[0] = span_scale
    scales[1] = span_scale
    scales[2] = speed_scale
    scales[3] = speed_scale
    for arena in range(n_arenas):
        a0 = arena * n
        b0 = arena * nb
        step = step_counts[arena]
        prep = 1.0 if step < prep_steps else 0.0
        time = step / max_cycles
        for i in range(n):
            me = a0 + i
            row[0] = 1.0 if is_hider[i] else 0.0
            row[1] = prep
            row[2] = time
            row[3] = agent_state[me, 0] / scale_x
            row[4] = agent_state[me, 1] / scale_y
            row[5] = agent_state[me, 2] * speed_scale
            row[6] = agent_state[me, 3] * speed_scale
            row[7] = math.cos(headings[me])
            row[8] = math.sin(headings[me])
            row[9] = 1.0 if holding[me] >= 0 else 0.0
            row[10] = 1.0 if lock_pressed[me] else 0.0
            at = agents_at
            for j in range(n):
                if j == i:
                    continue
                seen = 1.0 if sees_agents[me, j] else 0.0
                row[at] = 1.0 if is_hider[j] else 0.0
                row[at + 1] = seen
                for c in range(4):
                    row[at + 2 + c] = (agent_state[a0 + j, c] - agent_state[me, c]) * scales[c] * seen
                at += 6
            team = 0 if is_hider[i] else 1
            at = boxes_at
            for b in range(nb):
                seen = 1.0 if sees_boxes[me, b] else 0.0
                row[at] = seen
                for c in range(4):
                    row[at + 1 + c] = (box_state[b0 + b, c] - agent_state[me, c]) * scales[c] * seen
                turn = symmetry * box_state[b0 + b, 4]
                locker = lock_team[b0 + b]
                own = 1.0 if locker == team else 0.0
                other = 1.0 if (locker >= 0 and locker != team) else 0.0
                row[at + 5] = math.cos(turn) * seen
                row[at + 6] = math.sin(turn) * seen
                row[at + 7] = own * seen
                row[at + 8] = other * seen
                at += 9
            for r in range(n_rays):
                row[rays_at + r] = rays[me, r] * ray_scale
            for c in range(size):  # numpy's clip: nan stays, a bound only when strictly beyond it
                v = row[c]
                if not math.isnan(v):
                    v = v if v > low[c] else low[c]
                    v = v if v < high[c] else high[c]
                out[me, c] = np.float32(v)


#: The compiled kernel, or None without numba.
observations = compiled(_observations)
