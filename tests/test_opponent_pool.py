"""The opponent pool of the self-play recipe: in its arenas the hiders are random play or a frozen
past learner, one opponent per episode, on the default game; their steps are left out of training."""

import json

import numpy as np
import pytest
import torch
from gymnasium import spaces

from envs import hide_and_seek_v1
from policies.hide_and_seek import emergence
from policies.hide_and_seek.opponent_pool import PAST, RANDOM, HiderPool, PoolRolloutBuffer
from policies.random_policy import RandomPolicy
from policies.sb3_vec_env import SB3VectorEnv
from policies.hide_and_seek.schedules import schedules
from policies.hide_and_seek.selfplay import SelfPlayConfig, base_envs, hider_pool, selfplay_model, state_vector_env

#: Four arenas of one 20-step episode per rollout (320 agent-steps): 0-1 the curriculum, 2 the
#: default game (from a clock of 1), 3 the pool's, which takes a snapshot every rollout.
CONFIG = SelfPlayConfig(n_envs=4, n_steps=20, batch_size=80, n_epochs=1, net_arch=(8,), curriculum_share=1.0, default_game_share=0.5,
                        curriculum=(("box_at_door_probability", 1.0, 0.0),), curriculum_gate=None, default_game_clock=1,
                        pool_share=0.25, pool_snapshot_every=320)  # fmt: skip


def env_fn():
    return hide_and_seek_v1.parallel_env(max_cycles=20)


def test_the_pool_plays_its_arenas_hiders_on_the_default_game_and_they_are_not_trained_on():
    model, vec = selfplay_model(env_fn, CONFIG, seed=0)
    records, envs = [], base_envs(vec)
    model.learn(1600, callback=schedules(CONFIG, 10**7, records, vec_envs=envs))  # five rollouts
    pool = hider_pool(vec)
    assert pool.arenas == [3] and len(pool.snapshots) == 4  # at the starts of rollouts 2-5
    # Every arena's episodes end on the same step, arena after arena: the pool's is every fourth.
    assert [r["hider_opponent"] for i, r in enumerate(records) if i % 4 != 3] == ["learner"] * 15
    pooled = records[3::4]
    assert [r["curriculum_arena"] for r in pooled] == [False] * 5 and [r["box_at_door_probability"] for r in pooled] == [0.0] * 5
    # Episodes 1-2 come before any snapshot was drawn; an arena takes up a draw at its next episode.
    assert [r["hider_opponent"] for r in pooled[:2]] == [RANDOM] * 2 and {r["hider_opponent"] for r in pooled} <= {RANDOM, PAST}
    assert envs[0].box_at_door_probability == pytest.approx(1.0, abs=1e-3) and envs[3].box_at_door_probability == 0.0
    trained = model.rollout_buffer.trained  # the last rollout: steps x slots, 4 slots per arena, hiders first
    assert trained.shape == (20, 16) and not trained[:, 12:14].any() and trained[:, :12].all() and trained[:, 14:].all()


def test_a_resumed_emergence_training_keeps_the_pools_snapshots_and_their_cadence(tmp_path):
    """The emergence training (policies.hide_and_seek.emergence.train, on hide_and_seek_v1's defaults)
    to 960 agent-steps, then run again on the same folder to 1,600: the resumed pool starts with the
    first run's snapshots, tensor for tensor, and takes the next ones on the same 320-step cadence
    (an unbroken run's 320, 640, 960, 1280)."""
    args = dict(work=str(tmp_path), chunk=640, seed=0, minutes=10.0)  # CONFIG's rollouts: 320 agent-steps
    first = hider_pool(emergence.train(config=CONFIG, steps=960, **args).get_env())
    assert first.snapshot_steps == [320, 640]
    before = [{k: v.clone() for k, v in frozen.state_dict().items()} for frozen in first.snapshots]
    saved = json.loads((tmp_path / "progress.json").read_text())["pool"]
    assert saved == {"snapshots": ["snapshot_320.pt", "snapshot_640.pt"], "next_snapshot": 960}

    resumed = hider_pool(emergence.train(config=CONFIG, steps=1600, **args).get_env())
    assert resumed is not first and resumed.snapshot_steps == [320, 640, 960, 1280]
    for old, frozen in zip(before, resumed.snapshots):
        now = frozen.state_dict()
        assert old.keys() == now.keys() and all(torch.equal(old[k], now[k]) for k in old)
    assert sorted(p.name for p in (tmp_path / "pool").iterdir()) == [f"snapshot_{n}.pt" for n in (1280, 320, 640, 960)]


def pool_over_two_arenas(random_share: float, seed: int = 5):
    arenas = state_vector_env(env_fn, 2)
    inner = SB3VectorEnv(arenas, truncation_is_terminal=True)
    inner.seed(0)
    return HiderPool(inner, arenas.envs[0], [1], random_share, seed=seed), inner, arenas.envs[0]


def test_random_play_replaces_the_pool_arenas_hiders_only():
    pool, inner, env = pool_over_two_arenas(random_share=1.0)
    pool.reset()
    reference = RandomPolicy(env, seed=5 + 1 + 1)  # the pool's player for arena 1
    for _ in range(3):
        pool.step_async(np.zeros((8, 5), dtype=np.int64))
        sent = inner._actions
        expected = reference.act({"hider_0": None, "hider_1": None})
        assert sent[4].tolist() == expected["hider_0"].tolist() and sent[5].tolist() == expected["hider_1"].tolist()
        assert not sent[[0, 1, 2, 3, 6, 7]].any()
        assert pool.replaced.tolist() == [False] * 4 + [True, True, False, False]
        pool.step_wait()


def test_a_past_self_is_frozen_and_taken_up_when_the_episode_ends():
    config = SelfPlayConfig(n_envs=2, n_steps=20, batch_size=40, n_epochs=1, net_arch=(8,), default_game_share=0.5)
    model, _ = selfplay_model(env_fn, config, seed=0)
    pool, inner, _ = pool_over_two_arenas(random_share=0.0)
    pool.snapshot(model)
    frozen = pool.snapshots[0]
    before = {k: v.clone() for k, v in frozen.state_dict().items()}
    assert all(torch.equal(before[k], v) for k, v in model.policy.state_dict().items())
    model.learn(80)
    assert all(torch.equal(before[k], v) for k, v in frozen.state_dict().items())
    assert not all(torch.equal(before[k], v) for k, v in model.policy.state_dict().items())

    observations = pool.reset()
    pool.draw()  # a past self for the next episode: the one in play stays random
    assert pool.playing[1][0] == RANDOM and pool._next[1] == (PAST, frozen)
    for step in range(20):
        pool.step_async(np.zeros((8, 5), dtype=np.int64))
        assert pool.playing[1][0] == RANDOM
        observations, _, dones, _ = pool.step_wait()
    assert dones.all() and pool.finished_against(1) == RANDOM and pool.playing[1] == (PAST, frozen)
    torch.manual_seed(7)
    pool.step_async(np.zeros((8, 5), dtype=np.int64))
    torch.manual_seed(7)
    expected, _ = frozen.predict(observations[[4, 5]], deterministic=False)
    assert inner._actions[[4, 5]].tolist() == expected.tolist() and not inner._actions[[0, 1, 2, 3, 6, 7]].any()


def test_arenas_playing_one_past_self_share_its_forward_pass():
    """Two pool arenas with the same snapshot get their hiders' actions from one batch: the
    frozen policy's own sampling over both arenas' rows (SB3's ``predict``, one call)."""
    config = SelfPlayConfig(n_envs=2, n_steps=20, batch_size=40, n_epochs=1, net_arch=(8,), default_game_share=0.5)
    model, _ = selfplay_model(env_fn, config, seed=0)
    arenas = state_vector_env(env_fn, 3)
    inner = SB3VectorEnv(arenas, truncation_is_terminal=True)
    inner.seed(0)
    pool = HiderPool(inner, arenas.envs[0], [0, 2], random_share=0.0, seed=5)
    pool.snapshot(model)
    frozen = pool.snapshots[0]
    observations = pool.reset()
    pool.playing = {0: (PAST, frozen), 2: (PAST, frozen)}
    torch.manual_seed(11)
    pool.step_async(np.zeros((12, 5), dtype=np.int64))
    torch.manual_seed(11)
    expected, _ = frozen.predict(observations[[0, 1, 8, 9]], deterministic=False)
    assert inner._actions[[0, 1, 8, 9]].tolist() == expected.tolist()
    assert not inner._actions[[2, 3, 4, 5, 6, 7, 10, 11]].any()


def test_the_buffer_yields_only_the_steps_kept_for_training():
    buffer = PoolRolloutBuffer(3, spaces.Box(-10, 10, (2,)), spaces.Discrete(2), n_envs=2)
    buffer.reset()
    for step in range(3):
        if step == 1:
            buffer.leave_out(np.array([False, True]))
        observations = np.array([[step, 0], [step, 1]], dtype=np.float32)
        buffer.add(observations, np.zeros((2, 1)), np.ones(2), np.zeros(2), torch.zeros(2), torch.zeros(2))
    buffer.compute_returns_and_advantage(torch.zeros(2), np.zeros(2))
    seen = [tuple(row) for batch in buffer.get(batch_size=2) for row in batch.observations.tolist()]
    assert sorted(seen) == [(0, 0), (0, 1), (1, 0), (2, 0), (2, 1)]


def test_bad_pool_settings_are_refused_by_name():
    with pytest.raises(ValueError, match=r"pool_share: its 3 arenas \(round\(pool_share \* n_envs\)\) must be among the 2 default-game arenas"):
        SelfPlayConfig(pool_share=0.1875)
    with pytest.raises(ValueError, match=r"pool_share: its 1 arenas .* among the 0 default-game arenas .* got pool_share=0.0625 with default_game_share=0.0"):
        SelfPlayConfig(pool_share=0.0625, default_game_share=0.0)
    with pytest.raises(ValueError, match=r"pool_share: must lie in \[0.0, 1.0\]"):
        SelfPlayConfig(pool_share=-0.1)
    assert SelfPlayConfig(pool_share=0.125).pool_arenas == 2 and SelfPlayConfig(n_envs=2, pool_share=0.125).pool_arenas == 0
    with pytest.raises(ValueError, match=r"pool_random_share: must lie in \[0.0, 1.0\]"):
        SelfPlayConfig(pool_random_share=1.5)
    with pytest.raises(ValueError, match="pool_snapshot_every: must lie in"):
        SelfPlayConfig(pool_snapshot_every=0)
    arenas = state_vector_env(env_fn, 2)
    with pytest.raises(ValueError, match=r"arenas: must lie in \[0, 2\), got \[2\]"):
        HiderPool(SB3VectorEnv(arenas), arenas.envs[0], [2], 0.5)


def test_a_pool_refuses_to_keep_a_past_self_that_does_not_act_discretely():
    """The pool samples its past selves' discrete actions itself (no clipping or unscaling as SB3's
    predict gives Box actions), so a model with Box actions is refused when it is kept."""
    config = SelfPlayConfig(n_envs=2, n_steps=20, batch_size=40, n_epochs=1, net_arch=(8,), default_game_share=0.5)
    model, _ = selfplay_model(env_fn, config, seed=0)
    pool, _, _ = pool_over_two_arenas(random_share=0.0)
    model.action_space = spaces.Box(-1.0, 1.0, (2,))
    with pytest.raises(ValueError, match="discrete"):
        pool.snapshot(model)
    assert pool.snapshots == []
