"""Invariants of hide_and_seek_v0 over generated configurations (hypothesis, derandomised: never flaky)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from envs import hide_and_seek_v0


@settings(max_examples=12, deadline=None, derandomize=True)
@given(
    layout=st.sampled_from(["quadrant", "rooms"]),
    n_hiders=st.integers(1, 3),
    n_seekers=st.integers(1, 3),
    n_boxes=st.integers(0, 3),
    prep=st.sampled_from([0.0, 0.25]),
    seed=st.integers(0, 2**16),
)
def test_observations_in_space_rewards_zero_sum_by_team_bodies_in_play(layout, n_hiders, n_seekers, n_boxes, prep, seed):
    env = hide_and_seek_v0.parallel_env(
        layout=layout, n_hiders=n_hiders, n_seekers=n_seekers, n_boxes=n_boxes, prep_fraction=prep, max_cycles=40
    )
    obs, infos = env.reset(seed=seed)
    space = env.observation_space(env.possible_agents[0])
    rng = np.random.default_rng(seed)
    hiders = [a for a in env.possible_agents if a.startswith("hider")]
    seekers = [a for a in env.possible_agents if a.startswith("seeker")]
    step = 0
    while env.agents:
        obs, rewards, terminations, truncations, infos = env.step(
            {a: rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents}
        )
        step += 1
        assert all(space.contains(o) for o in obs.values())
        in_prep = step <= env.config.prep_steps
        hider_r = {rewards[a] for a in hiders}
        seeker_r = {rewards[a] for a in seekers}
        assert len(hider_r) == 1 and len(seeker_r) == 1  # nobody leaves the walled play area
        assert hider_r == ({0.0} if in_prep else {-next(iter(seeker_r))})
        assert in_prep or hider_r in ({1.0}, {-1.0})
        assert infos[hiders[0]]["hider_seen"] == any(infos[s]["seen"] for s in seekers)
        held = [infos[a]["holding"] for a in env.possible_agents]
        assert all(-1 <= h < n_boxes for h in held)
        # Nothing tunnels out of the arena, and a locked box is never held.
        assert not any(info["out_of_play_area"] for info in infos.values())
        locks = env.box_locks
        assert all(locks[h] is None for h in held if h >= 0)
    assert step == 40
