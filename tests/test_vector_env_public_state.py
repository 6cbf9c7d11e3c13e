"""An arena of hide-and-seek's vector env answers its public state as the parallel env does, at
every step: scripted players and opponent pools read it (``policies.hide_and_seek.scripted``:
``agent_positions``, ``box_locks``, ``in_preparation``...), and in the batched step it once went
stale (``step_count`` and ``in_preparation`` kept their reset values: a pool's scripted seekers
were told it was always preparation)."""

import numpy as np
import pytest

from envs import hide_and_seek_v1, hide_and_seek_v2

PROPERTIES = ("agent_positions", "agent_headings", "box_positions", "box_angles", "box_half_extents", "is_hider",
              "step_count", "prep_steps", "box_locks", "holding", "sees_agents", "sees_boxes", "in_preparation")  # fmt: skip


def same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    return a == b


@pytest.mark.parametrize("module", [hide_and_seek_v1, hide_and_seek_v2], ids=["v1", "v2"])
def test_every_arena_reports_the_parallel_envs_public_state_at_every_step(module):
    kwargs = {"max_cycles": 14, "prep_fraction": 0.5}
    vector = module.vector_env(2, **kwargs)
    vector.reset(seed=50)
    twins = [module.parallel_env(**kwargs) for _ in range(2)]
    for k, twin in enumerate(twins):
        twin.reset(seed=50 + k)
    agents = twins[0].possible_agents
    rng = np.random.default_rng(3)
    nvec = twins[0].action_space(agents[0]).nvec
    for step in range(20):  # past the first autoreset
        for k, twin in enumerate(twins):
            arena = vector.envs[k]
            for name in PROPERTIES:
                assert same(getattr(arena, name), getattr(twin, name)), f"step {step}, arena {k}: {name}"
        actions = rng.integers(0, nvec, size=(2 * len(agents), len(nvec)))
        vector.step(actions)
        for k, twin in enumerate(twins):
            twin.step({a: actions[k * len(agents) + j] for j, a in enumerate(agents)})
            if not twin.agents:
                twin.reset()
