"""Seeded trajectories of every env and version, as SHA-256 digests: the refactoring yardstick.

Each case plays seeded random actions through a parallel env or through the env's batched
``vector_env`` and hashes every byte into three digests: the **trajectory** (observations,
rewards, terminations, truncations), the **infos** (the numeric infos of every reset and
step) and the **frames** (for a parallel env with a render mode, a frame every 25 steps); a
vector case has only the first. A change of dynamics, rewards or observations changes the
trajectory digest (a new env version); a change of what infos report or of the drawing
changes only its own digest; a change that only moves code changes none. ``tests/test_trajectory_digests.py`` holds the recorded digests and
compares; ``python tests/trajectory_digests.py`` prints them.
"""

from __future__ import annotations

import hashlib
import importlib
import numbers
import sys

import numpy as np

#: (case name, versioned env module, env kwargs, parallel or vector, steps).
CASES = (
    ("warehouse_v0 garment", "envs.warehouse_v0", {"max_cycles": 120, "render_mode": "rgb_array"}, "parallel", 120),
    ("warehouse_v0 tiny 1 robot", "envs.warehouse_v0", {"layout": "tiny", "n_robots": 1, "max_cycles": 60}, "parallel", 60),
    ("warehouse_v0 large 8 robots agent_id", "envs.warehouse_v0", {"layout": "large", "n_robots": 8, "agent_id": True, "max_cycles": 80}, "parallel", 80),
    ("warehouse_v0 continuous", "envs.warehouse_v0", {"continuous": True, "max_cycles": 60}, "parallel", 60),
    ("warehouse_v0 batch task", "envs.warehouse_v0", {"layout": "tiny", "n_robots": 2, "task": "batch", "n_parts": 3, "max_cycles": 200}, "parallel", 200),
    ("warehouse_v0 vector 4", "envs.warehouse_v0", {"max_cycles": 50}, "vector", 120),
    ("hide_and_seek_v0", "envs.hide_and_seek_v0", {"max_cycles": 120, "render_mode": "rgb_array"}, "parallel", 120),
    ("hide_and_seek_v1", "envs.hide_and_seek_v1", {"render_mode": "rgb_array"}, "parallel", 80),
    ("hide_and_seek_v1 random doors", "envs.hide_and_seek_v1", {"random_doors": True, "max_cycles": 60}, "parallel", 60),
    ("hide_and_seek_v1 vector 4", "envs.hide_and_seek_v1", {"max_cycles": 40}, "vector", 90),
    ("hide_and_seek_v2", "envs.hide_and_seek_v2", {"render_mode": "rgb_array"}, "parallel", 96),
)


def _update_infos(digest, infos: dict) -> None:
    """The numeric leaves of ``infos`` (nested dicts and sequences too), in sorted key order."""

    def walk(value) -> None:
        if isinstance(value, dict):
            for key in sorted(value, key=str):
                digest.update(str(key).encode())
                walk(value[key])
        elif isinstance(value, (list, tuple)):
            for item in value:
                walk(item)
        elif isinstance(value, np.ndarray):
            digest.update(np.ascontiguousarray(value).tobytes())
        elif isinstance(value, (bool, np.bool_)):
            digest.update(b"T" if value else b"F")
        elif isinstance(value, numbers.Number):
            digest.update(np.float64(value).tobytes())
        elif isinstance(value, str):
            digest.update(value.encode())

    walk(infos)


def _random_actions(space, rng: np.random.Generator):
    if hasattr(space, "nvec"):
        return rng.integers(0, space.nvec)
    if hasattr(space, "n"):
        return int(rng.integers(0, space.n))
    return rng.uniform(space.low, space.high).astype(space.dtype)


def parallel_digest(module: str, kwargs: dict, steps: int) -> tuple[str, str, str | None]:
    """(trajectory, infos, frames) digests of ``steps`` seeded random steps of the parallel env
    (frames None without a render mode)."""
    env = importlib.import_module(module).parallel_env(**kwargs)
    trajectory, infos_digest, frames = hashlib.sha256(), hashlib.sha256(), hashlib.sha256()
    seed, taken = 0, 0
    while taken < steps:
        observations, infos = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for agent in sorted(observations):
            trajectory.update(observations[agent].tobytes())
        _update_infos(infos_digest, infos)
        while env.agents and taken < steps:
            actions = {agent: _random_actions(env.action_space(agent), rng) for agent in env.agents}
            observations, rewards, terminations, truncations, infos = env.step(actions)
            for agent in sorted(observations):
                trajectory.update(observations[agent].tobytes())
                trajectory.update(np.float64(rewards[agent]).tobytes())
                trajectory.update(bytes([terminations[agent], truncations[agent]]))
            _update_infos(infos_digest, infos)
            if env.render_mode is not None and taken % 25 == 0:
                frames.update(np.ascontiguousarray(env.render()).tobytes())
            taken += 1
        seed += 1
    rendered = env.render_mode is not None
    env.close()
    return trajectory.hexdigest(), infos_digest.hexdigest(), frames.hexdigest() if rendered else None


def vector_digest(module: str, kwargs: dict, steps: int, num_envs: int = 4) -> tuple[str, None, None]:
    """(trajectory digest, None, None) of ``steps`` seeded random steps of ``num_envs`` arenas
    (observations, rewards, terminations, truncations; no infos or frames)."""
    vector = importlib.import_module(module).vector_env(num_envs=num_envs, **kwargs)
    digest = hashlib.sha256()
    observations, _ = vector.reset(seed=3)
    digest.update(np.ascontiguousarray(observations).tobytes())
    rng = np.random.default_rng(3)
    for _ in range(steps):
        actions = np.stack([_random_actions(vector.single_action_space, rng) for _ in range(vector.num_envs)])
        observations, rewards, terminations, truncations, _infos = vector.step(actions)
        for array in (observations, rewards, terminations, truncations):
            digest.update(np.ascontiguousarray(array).tobytes())
    vector.close()
    return digest.hexdigest(), None, None


def digests() -> dict[str, tuple[str, str | None, str | None]]:
    out = {}
    for name, module, kwargs, kind, steps in CASES:
        out[name] = (parallel_digest if kind == "parallel" else vector_digest)(module, kwargs, steps)
    return out


if __name__ == "__main__":
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))
    for name, value in digests().items():
        print(f"    {name!r}: {value!r},")
