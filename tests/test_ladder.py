"""The emergence ladder (policies.hide_and_seek.ladder): a reverse curriculum moved on the hiders'
success against every group of seekers, never on time; and the seekers' opponent pool it reads."""

import json
from dataclasses import asdict, replace

import numpy as np
import pytest

from envs import hide_and_seek_v2
from envs.hide_and_seek import forts
from policies.hide_and_seek import emergence
from policies.hide_and_seek.ladder import DEFAULT_RUNGS, LEARNER_SEEKERS, POOL_SEEKERS, Ladder, Rung
from policies.hide_and_seek.opponent_pool import PAST, SeekerPool
from policies.hide_and_seek.scripted import RaidingSeekers
from policies.hide_and_seek.schedules import schedules
from policies.hide_and_seek.selfplay import SelfPlayConfig, base_envs, seeker_pool, selfplay_model, state_vector_env
from policies.sb3_vec_env import SB3VectorEnv

RUNGS = (Rung("near", (("box_at_door_probability", 1.0),)), Rung("far", (("hider_room_probability", 1.0),)), Rung("game"))


def feed(ladder, group, values, rung=None, step0=0):
    moves = []
    for i, v in enumerate(values):
        moved = ladder.observe(ladder.position if rung is None else rung, group, v, step0 + i, 0.5 * (step0 + i))
        if moved:
            moves.append(moved)
    return moves


def test_the_ladder_advances_only_when_every_group_holds_the_rung():
    ladder = Ladder(RUNGS, advance=0.7, retreat=0.3, episodes=4, groups=(LEARNER_SEEKERS, POOL_SEEKERS))
    assert feed(ladder, LEARNER_SEEKERS, [1.0] * 10) == [] and ladder.position == 0  # the pool's window is still empty
    assert feed(ladder, POOL_SEEKERS, [0.9, 0.8, 0.6]) == []  # three of four episodes: not yet a window
    assert feed(ladder, POOL_SEEKERS, [0.7], step0=3) == ["advance"]  # the window's mean: 0.75 >= 0.7
    assert ladder.position == 1 and ladder.held["near"]["agent_steps"] == 3 and ladder.held["near"]["cpu_seconds"] == 1.5
    assert ladder.events[-1]["why"] == "advance" and ladder.events[-1]["hidden"] == {LEARNER_SEEKERS: 1.0, POOL_SEEKERS: pytest.approx(0.75)}
    assert all(len(w) == 0 for w in ladder.windows.values())  # a new rung starts with empty windows


def test_a_collapse_against_any_group_retreats_one_rung_and_the_first_rung_never_retreats():
    ladder = Ladder(RUNGS, advance=0.7, retreat=0.3, episodes=3)
    assert feed(ladder, LEARNER_SEEKERS, [0.0] * 5) == [] and ladder.position == 0
    feed(ladder, LEARNER_SEEKERS, [0.9] * 3)
    assert ladder.position == 1
    assert feed(ladder, LEARNER_SEEKERS, [0.2, 0.3, 0.35]) == ["retreat"] and ladder.position == 0  # mean 0.283 < 0.3
    assert "far" not in ladder.held and [e["to"] for e in ladder.events] == [1, 0]


def test_episodes_of_another_rung_or_group_are_not_counted():
    ladder = Ladder(RUNGS, advance=0.7, retreat=0.3, episodes=2, groups=(LEARNER_SEEKERS,))
    assert feed(ladder, LEARNER_SEEKERS, [1.0, 1.0], rung=1) == [] and len(ladder.windows[LEARNER_SEEKERS]) == 0
    assert feed(ladder, POOL_SEEKERS, [1.0, 1.0]) == [] and ladder.position == 0


def test_without_fixed_groups_every_group_met_must_hold_the_rung_on_its_own():
    """The recipe's gate: a group joins with its first episode; a weak group's high figure cannot
    lift a strong group's low one (there is no pooled mean), and the strong group decides."""
    ladder = Ladder(RUNGS, advance=0.7, retreat=0.3, episodes=3)
    assert feed(ladder, LEARNER_SEEKERS, [1.0, 1.0]) == [] and feed(ladder, "past", [1.0, 1.0, 1.0]) == []
    assert feed(ladder, "raiding-around-boxes", [0.5, 0.5, 0.5]) == [] and ladder.position == 0  # pooled with "past": 0.75
    assert feed(ladder, LEARNER_SEEKERS, [1.0]) == []  # every window full now, the raiders' 0.5 holds it back
    assert feed(ladder, "raiding-around-boxes", [0.9, 0.9, 0.9]) == ["advance"] and ladder.position == 1
    assert set(ladder.held["near"]["hidden"]) == {LEARNER_SEEKERS, "past", "raiding-around-boxes"}


def test_the_last_rung_is_held_but_not_left_and_the_state_survives_json():
    ladder = Ladder(RUNGS, advance=0.5, retreat=0.1, episodes=2, groups=(LEARNER_SEEKERS,))
    feed(ladder, LEARNER_SEEKERS, [1.0] * 8)
    assert ladder.position == 2 and set(ladder.held) == {"near", "far", "game"} and len(ladder.events) == 2
    ladder.observe(2, LEARNER_SEEKERS, 0.4, 99, 9.0)
    again = Ladder.from_state(json.loads(json.dumps(ladder.state())))
    assert again.state() == ladder.state() and again.rung == RUNGS[2] and list(again.windows[LEARNER_SEEKERS]) == [1.0, 0.4]


def test_a_fort_gated_rung_is_held_only_with_forts_and_the_gate_survives_json_and_the_config():
    """Hidden in every episode does not hold a rung gated on forts until forts stand in at least
    its gate's share of its last episodes (every group together); the forts' window, the gate and
    the held rung's fort rate go through the ladder's state and the recipe's config."""
    rungs = (Rung("plank", (("box_at_door_probability", 1.0),), fort_gate=0.5), Rung("game"))
    ladder = Ladder(rungs, advance=0.7, retreat=0.3, episodes=4)
    for _ in range(8):
        assert ladder.observe(0, LEARNER_SEEKERS, 1.0, 1, 1.0, fort=0.0) is None
    assert ladder.fort_rate() == 0.0 and ladder.position == 0
    assert ladder.observe(0, "past", 1.0, 2, 2.0, fort=1.0) is None  # the past seekers' window: 1 of 4
    again = Ladder.from_state(json.loads(json.dumps(ladder.state())))
    assert again.state() == ladder.state() and again.rung.fort_gate == 0.5 and list(again.forts) == [0.0, 0.0, 0.0, 1.0]
    assert [again.observe(0, "past", 1.0, 3 + i, 3.0, fort=1.0) for i in range(2)] == [None, None]  # past: 3 of 4
    assert again.observe(0, LEARNER_SEEKERS, 1.0, 5, 5.0, fort=0.0) is None  # forts 0.75, past's window not full
    assert again.observe(0, "past", 1.0, 6, 6.0, fort=0.0) == "advance"  # every window full; forts 0.5 >= 0.5
    assert again.held["plank"]["fort"] == 0.5 and again.events[-1]["fort"] == 0.5 and len(again.forts) == 0
    config = SelfPlayConfig(ladder=tuple(r.to_json() for r in rungs))
    assert Rung.from_json(SelfPlayConfig.from_dict(json.loads(json.dumps(asdict(config)))).ladder[0]) == rungs[0]
    with pytest.raises(ValueError, match="fort_gate"):
        Rung("bad", fort_gate=1.5)


def test_rungs_set_every_knob_and_bad_rungs_are_refused_by_name():
    assert RUNGS[0].values()["box_at_door_probability"] == 1.0 and RUNGS[0].values()["fort_bonus"] == 0.0
    assert DEFAULT_RUNGS[-1].values() == {k: 0.0 for k in DEFAULT_RUNGS[-1].values()}  # the default game
    with pytest.raises(ValueError, match="unknown knob 'box_at_door_probabilty'"):
        Rung("typo", (("box_at_door_probabilty", 1.0),))
    with pytest.raises(ValueError, match="box_at_door_probability"):
        Rung("range", (("box_at_door_probability", 2.0),))
    with pytest.raises(ValueError, match="retreat"):
        Ladder(RUNGS, advance=0.5, retreat=0.6)
    with pytest.raises(ValueError, match="ladder rung 'x'"):
        SelfPlayConfig(ladder=(("x", (("nope", 1.0),)),))


def test_the_first_rung_is_one_push_and_a_lock_from_a_fort():
    """The default ladder's first start: a plank 0.12-0.3 m in front of the door's covering pose, a
    hider behind it; locked where it lies it is no fort (a lock at once must not pay), and pushed
    onto the covering pose and locked it is one."""
    env = hide_and_seek_v2.parallel_env()
    room, cfg = hide_and_seek_v2.parallel_env().config.room, env.config
    pose, angle = forts.covering_pose(room.doors[0], cfg.wall_thickness, cfg.box_dimensions)
    locked = np.array([True] + [False] * (cfg.n_boxes - 1))
    for seed in range(5):
        env.reset(seed=seed, options=DEFAULT_RUNGS[0].values())
        offset = float(np.hypot(*(env.box_positions[0] - pose)))
        assert 0.12 - 1e-9 <= offset <= 0.3 + 1e-9
        assert not forts.is_fort(room, cfg.wall_thickness, env.box_positions, env.box_angles, env.box_half_extents, locked,
                                 env.arena.static_boxes)  # fmt: skip
        pushed = env.box_positions.copy()
        pushed[0] = pose
        assert forts.is_fort(room, cfg.wall_thickness, pushed, np.array([angle, env.box_angles[1]]), env.box_half_extents, locked,
                             env.arena.static_boxes)  # fmt: skip


def two_arena_seeker_pool(scripted_share: float):
    arenas = state_vector_env(lambda: hide_and_seek_v2.parallel_env(max_cycles=12, prep_fraction=0.5), 2)
    inner = SB3VectorEnv(arenas, truncation_is_terminal=True)
    inner.seed(0)
    pool = SeekerPool(inner, arenas.envs[0], [1], {"raiding": RaidingSeekers}, scripted_share, arenas.envs, seed=3)
    return pool, inner, arenas


def test_the_seeker_pool_plays_the_raiders_on_its_arena_and_leaves_the_hiders_to_the_learner():
    pool, inner, arenas = two_arena_seeker_pool(scripted_share=1.0)
    pool.reset()
    reference = RaidingSeekers(arenas.envs[1])  # the same script on the same (live) arena
    played_in_play = 0
    for step in range(12):
        preparing = step < 6  # 6 of the 12 steps are preparation
        expected = None if preparing else reference.act({"seeker_0": None, "seeker_1": None})
        sent_before = np.full((8, 5), 1, dtype=np.int64)
        pool.step_async(sent_before.copy())
        sent = inner._actions
        assert (sent[:6] == 1).all()  # arena 0 and arena 1's hiders: the learner's actions
        assert pool.replaced.tolist() == [False] * 6 + [True] * 2
        if preparing:
            assert (sent[6:] == 0).all()  # frozen seekers: the script is not asked
        else:
            played_in_play += 1
            assert np.array_equal(sent[6], expected["seeker_0"]) and np.array_equal(sent[7], expected["seeker_1"])
        pool.step_wait()
    assert played_in_play == 6 and pool.finished_against(1) == "raiding" and pool.finished_against(0) == "learner"


def test_the_seeker_pool_draws_past_seekers_once_it_has_snapshots():
    pool, _, _ = two_arena_seeker_pool(scripted_share=0.0)
    pool.draw()
    assert pool._next[1][0] == "raiding"  # no snapshot yet: the script
    pool.snapshots.append(object())
    pool.draw()
    assert pool._next[1][0] == PAST


#: Four arenas of one 12-step episode per rollout: 0-2 the ladder (2 with the pool's raiders), 3 the default game.
CONFIG = SelfPlayConfig(n_envs=4, n_steps=12, batch_size=48, n_epochs=1, net_arch=(8,), curriculum=(), curriculum_gate=None,
                        ladder=tuple(r.to_json() for r in RUNGS), ladder_gate=(0.0, 0.0, 1), seeker_pool_share=0.25,
                        seeker_pool_scripted=("raiding",), seeker_pool_scripted_share=1.0, pool_share=0.0,
                        default_game_share=0.25, default_game_clock=1)  # fmt: skip


def env_fn(**kwargs):
    return hide_and_seek_v2.parallel_env(max_cycles=12, prep_fraction=0.5, **kwargs)


def test_the_recipe_climbs_the_ladder_on_success_and_sets_each_rungs_knobs(tmp_path):
    """With a threshold of 0 a rung is held after one episode against each group. A rollout is one
    episode, and an episode plays the knobs set before it began (the first ones: the env's own
    defaults, no rung's, -1), so the episodes record rungs -1, 0, 0, 1 and the ladder moves after the
    second and the fourth (an episode of a rung left behind is not counted),
    the pool's arena records the raiders, and the default-game arena plays the last rung's knobs."""
    model, vec = selfplay_model(env_fn, CONFIG, seed=0)
    records, envs = [], base_envs(vec)
    callback = schedules(CONFIG, 10**6, records, vec_envs=envs)
    model.learn(4 * 192, callback=callback)  # four rollouts of 16 slots x 12 steps
    assert seeker_pool(vec).arenas == [2]
    assert [r["rung"] for r in records[0::4]] == [-1, 0, 0, 1] and [r["seeker_opponent"] for r in records[2::4]] == ["raiding"] * 4
    assert [r["seeker_opponent"] for r in records[0::4]] == ["learner"] * 4
    assert callback.ladder.position == 2 and set(callback.ladder.held) == {"near", "far"}
    assert [e["to"] for e in callback.ladder.events] == [1, 2]
    assert [r["box_at_door_probability"] for r in records[0::4]] == [0.0, 1.0, 1.0, 0.0]  # the defaults, "near", "far"
    assert envs[0].hider_room_probability == 1.0 and envs[0].box_at_door_probability == 0.0  # rung "far", set at the last rollout's start
    assert not records[-1]["curriculum_arena"] and records[-1]["hider_room_probability"] == 0.0  # default game: the last rung
    trained = model.rollout_buffer.trained  # the pool arena's seeker slots (arena 2: slots 10, 11) are left out
    assert not trained[:, 10:12].any() and trained[:, :10].all() and trained[:, 12:].all()


def test_a_resumed_training_keeps_the_ladder(tmp_path):
    """Two rollouts (the first episode no rung's, the second holds rung 0), then a resume for two more:
    the resumed ladder starts on rung 1 with the first run's events and held rungs, and moves on from there."""
    args = dict(work=str(tmp_path), chunk=384, seed=0, minutes=10.0)
    first = emergence.train(config=CONFIG, env_fn=env_fn, steps=384, **args)
    saved = json.loads((tmp_path / "progress.json").read_text())
    assert saved["ladder"]["position"] == 1 and saved["train_cpu_seconds"] > 0 and first.num_timesteps == 384
    emergence.train(config=CONFIG, env_fn=env_fn, steps=768, **args)
    again = json.loads((tmp_path / "progress.json").read_text())
    assert [e["to"] for e in again["ladder"]["events"]] == [1, 2] and again["ladder"]["events"][0] == saved["ladder"]["events"][0]
    assert again["ladder"]["held"]["near"] == saved["ladder"]["held"]["near"] and "far" in again["ladder"]["held"]
    assert again["train_cpu_seconds"] > saved["train_cpu_seconds"]


def test_a_lock_prior_makes_the_first_policy_press_lock_that_often_and_nothing_else_changes():
    """The second design's recipe starts its policy pressing lock (and unlock) a tenth of the
    steps instead of a third; every other component keeps SB3's even start."""
    config = SelfPlayConfig(n_envs=2, n_steps=96, batch_size=192, net_arch=(16, 16), lock_prior=0.1)
    model, vec = selfplay_model(hide_and_seek_v2.parallel_env, config, seed=0)
    obs = vec.reset()
    actions = np.concatenate([model.predict(obs, deterministic=False)[0] for _ in range(150)])
    lock = np.bincount(actions[:, -1], minlength=3) / len(actions)
    assert lock == pytest.approx([0.8, 0.1, 0.1], abs=0.03)
    assert np.bincount(actions[:, 3], minlength=2) / len(actions) == pytest.approx([0.5, 0.5], abs=0.04)
    even, _ = selfplay_model(hide_and_seek_v2.parallel_env, SelfPlayConfig(n_envs=2, n_steps=96, batch_size=192, net_arch=(16, 16)), seed=0)
    assert float(even.policy.action_net.bias.detach().abs().max()) == 0.0
    with pytest.raises(ValueError, match="lock_prior"):
        SelfPlayConfig(lock_prior=0.6)


def test_a_resume_with_a_changed_ladder_plays_the_new_rungs_from_the_rung_it_stood_on(tmp_path):
    """A resume whose recipe inserts a rung after the one the training stands on ("far") keeps that
    rung, its windows (the rung is unchanged), held rungs and moves, then climbs the new ladder; a
    ladder without the current rung is refused, naming ``ladder``."""
    args = dict(work=str(tmp_path), chunk=384, seed=0, minutes=10.0)
    emergence.train(config=CONFIG, env_fn=env_fn, steps=384, **args)
    saved = json.loads((tmp_path / "progress.json").read_text())
    assert saved["ladder"]["position"] == 1 and saved["ladder"]["rungs"][1][0] == "far"
    between = Rung("farther", (("box_at_door_probability", 1.0), ("hider_room_probability", 0.5)))
    rungs = [Rung.from_json(r) for r in CONFIG.ladder]
    changed = replace(CONFIG, ladder=tuple(r.to_json() for r in (rungs[0], rungs[1], between, *rungs[2:])))

    emergence.train(config=changed, env_fn=env_fn, steps=768, **args)

    again = json.loads((tmp_path / "progress.json").read_text())
    assert [r[0] for r in again["ladder"]["rungs"]] == ["near", "far", "farther", *[r[0] for r in CONFIG.ladder[2:]]]
    assert again["ladder"]["events"][0] == saved["ladder"]["events"][0]
    assert [e["to"] for e in again["ladder"]["events"]] == [1, 2] and set(again["ladder"]["held"]) == {"near", "far"}
    assert again["ladder"]["position"] == 2 and again["configs"][-1]["selfplay"]["ladder"][2][0] == "farther"
    ladder = Ladder([Rung.from_json(r) for r in saved["ladder"]["rungs"]], position=1)
    with pytest.raises(ValueError, match="ladder.*'far'"):  # the rung it stands on is gone
        ladder.with_rungs([rungs[0]], 0.7, 0.3, 150)
    with pytest.raises(ValueError, match="ladder.*'far'"):  # a rung inserted before it: the moves' positions would lie
        ladder.with_rungs([rungs[0], between, rungs[1]], 0.7, 0.3, 150)
    with pytest.raises(ValueError, match="ladder: this training folder trained on a ladder"):
        emergence.train(config=replace(CONFIG, ladder=None), env_fn=env_fn, steps=1152, **args)


def test_a_changed_ladder_keeps_the_current_rungs_windows_only_while_that_rung_is_the_same():
    ladder = Ladder(RUNGS, advance=0.9, retreat=0.1, episodes=4, position=1)
    feed(ladder, LEARNER_SEEKERS, [0.5, 0.5], rung=1)
    same = ladder.with_rungs((RUNGS[0], RUNGS[1], Rung("last", (("fort_bonus", 1.0),))), 0.9, 0.1, 4)  # a later rung changed
    assert same.position == 1 and list(same.windows[LEARNER_SEEKERS]) == [0.5, 0.5] and len(same.forts) == 2
    moved = Rung("far", (("hider_room_probability", 0.5),))  # the same name, another start
    other = ladder.with_rungs((RUNGS[0], moved, RUNGS[2]), 0.9, 0.1, 4)
    assert other.position == 1 and not other.windows and not other.forts
    longer = ladder.with_rungs(RUNGS, 0.9, 0.1, 8)  # another window length: the means would mix lengths
    assert not longer.windows and longer.episodes == 8


def test_rung_names_are_unique():
    with pytest.raises(ValueError, match="rungs: every rung needs its own name"):
        Ladder((RUNGS[0], RUNGS[0]))
