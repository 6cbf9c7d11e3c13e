"""The scripted hide-and-seek players: they play their own team only, and the game ranks them right."""

import numpy as np

from envs import hide_and_seek_v0, hide_and_seek_v1
from envs.hide_and_seek.actions import IDLE, LOCK
from marl.evaluate import TeamPolicy, run_episodes
from policies.random_policy import RandomPolicy
from policies.registry import opponents
from policies.hide_and_seek.scripted import ChasingSeekers, FortBuildingHiders, HidingHiders, RaidingAroundBoxes, RaidingSeekers


def played(hiders, seekers, episodes, seed=500, **kwargs):
    """(hidden fraction, fort) of each of ``episodes`` seeded episodes, one pair of teams playing them all."""
    def make(env):
        h, s = hiders(env), seekers(env)
        return TeamPolicy({a: h if a.startswith("hider") else s for a in env.possible_agents})

    records = run_episodes(make, lambda: hide_and_seek_v1.parallel_env(**kwargs), episodes, seed=seed)
    infos = [r["final_infos"]["hider_0"] for r in records]
    return [i["hidden_fraction"] for i in infos], [float(i["fort"]) for i in infos]


def hidden(hiders, seekers, episodes, **kwargs):
    fractions, forts = played(hiders, seekers, episodes, **kwargs)
    return float(np.mean(fractions)), float(np.mean(forts))


def test_scripted_fort_builders_stay_hidden_from_raiders():
    """The pivot grab (v0's, ``grab_joint="pivot"``) on the default quadrant, hiders spawned in their
    room, the planks starting across the door (the curriculum's easiest start): the builders lock
    the door in preparation and stay hidden."""
    fraction, fort = hidden(FortBuildingHiders, RaidingSeekers, 6, hider_spawn="room", box_at_door_probability=1.0, grab_joint="pivot")
    assert fraction >= 0.9 and fort >= 0.5


def test_scripted_fort_builders_from_natural_starts_in_the_room():
    """The pivot grab on the v1 quadrant (planks spawned anywhere in the room, no curriculum) with the
    hiders spawned in their room: from these natural starts the builders push a plank across the door
    and lock it, hidden >= 0.9 of play from the raiders over 20 seeded episodes (0.97 measured;
    0.956 +- 0.010 over seeds 1000-1199, 0.915 +- 0.014 over held-out seeds 3000-3199, so these
    20 seeds are a kind draw and the margin is thin). Hiders that only hide get 0.27 on the same starts."""
    fraction, fort = hidden(FortBuildingHiders, RaidingSeekers, 20, hider_spawn="room", grab_joint="pivot")
    assert fraction >= 0.9
    assert fort >= 0.3  # most forts are already locked when preparation ends (0.45 measured)


def test_scripted_fort_builders_from_natural_starts_anywhere():
    """The pivot grab, all other v1 defaults, hiders spawned anywhere: the builders are hidden 0.80
    of play from the raiders over these 20 episodes (0.884 +- 0.016 over seeds 1000-1199, which the
    script was tuned on; 0.870 +- 0.014 over held-out seeds 3000-3199), short of the issue's 0.9 (a
    plank turns freely about the hand: docs/experiments/2026-12-emergence.md); the test holds them to a margin below
    that, far above hiders that only hide (0.21 here). With v1's weld grab: the next test."""
    fraction, _ = hidden(FortBuildingHiders, RaidingSeekers, 20, grab_joint="pivot")
    assert fraction >= 0.75


def test_weld_fort_builders_from_natural_starts_anywhere():
    """The issue's test: all v1 defaults (the weld grab: a held plank keeps its angle and turns with
    its holder), hiders spawned anywhere: the builders carry a plank to the door and lock it,
    hidden >= 0.9 of play from the raiders over these 20 episodes (0.980 measured, fort
    rate at the end of preparation 0.50; 0.988 +- 0.005 over seeds 1000-1199, which the script
    was tuned on, and 0.969 +- 0.010 over held-out seeds 3000-3199, against 0.884 and 0.870 for
    the pivot grab's builders). Hiders that only hide get 0.21 on the same starts."""
    assert hide_and_seek_v1.parallel_env().config.grab_joint == "weld"  # v1's default
    fractions, forts = played(FortBuildingHiders, RaidingSeekers, 20)
    assert np.mean(fractions) >= 0.9
    assert np.mean(forts) >= 0.3
    # The builders keep nothing from one episode to the next: the run's most eventful episode plays the same alone.
    k = int(np.argmin(fractions))
    alone, _ = played(FortBuildingHiders, RaidingSeekers, 1, seed=500 + k)
    assert alone == [fractions[k]]


def test_weld_fort_builders_close_the_door_in_preparation_from_the_room():
    """v1 (the weld grab), hiders spawned in their room: the fort stands when preparation ends in nearly
    every episode (all 8 here; 0.95 of seeds 1000-1199, 0.92 of held-out 3000-3199) and the hiders
    are hardly ever seen (1.0 here and over seeds 1000-1199, 0.992 over 3000-3199)."""
    fraction, fort = hidden(FortBuildingHiders, RaidingSeekers, 8, hider_spawn="room")
    assert fraction >= 0.95 and fort >= 0.75


def test_raiders_find_hiders_that_only_hide():
    fraction, fort = hidden(HidingHiders, RaidingSeekers, 6, hider_spawn="room")
    assert fraction < 0.6 and fort == 0.0
    chased, _ = hidden(HidingHiders, ChasingSeekers, 6, hider_spawn="room")
    assert chased > fraction  # a chaser without path planning does not get into the room


def test_each_scripted_team_acts_for_its_own_agents_only():
    env = hide_and_seek_v1.parallel_env()
    obs, _ = env.reset(seed=1)
    for name, player in opponents(env).items():
        actions = player(env).act(obs)
        assert sorted(actions) == sorted(a for a in env.agents if a.startswith(player.team)), name
        assert all(env.action_space(a).contains(x) for a, x in actions.items())
    random_actions = RandomPolicy(env).act(obs)
    assert sorted(random_actions) == sorted(env.agents)


def play_checking_actions(env, seed: int, teams, label) -> None:
    """One whole episode of ``teams`` (each acting for its own agents): every step gives each live
    agent exactly one action its space holds, and the episode runs its ``max_cycles``."""
    observations, _ = env.reset(seed=seed)
    steps = 0
    while env.agents:
        actions = {agent: action for team in teams for agent, action in team.act(observations).items()}
        assert sorted(actions) == sorted(env.agents), label
        assert all(env.action_space(a).contains(x) for a, x in actions.items()), label
        observations, *_ = env.step(actions)
        steps += 1
    assert steps == env.config.max_cycles, label


def test_fort_builders_play_every_variant_with_valid_actions():
    """No room ('rooms' layout), no planks, random doors with three hiders, v0's thick walls (and
    the first and third with the pivot grab too): the builders fall back to hiding where there is
    nothing to build and always send valid actions."""
    variants = ((hide_and_seek_v1, {"layout": "rooms"}), (hide_and_seek_v1, {"n_boxes": 0}),
                (hide_and_seek_v1, {"random_doors": True, "n_hiders": 3}), (hide_and_seek_v0, {"max_cycles": 40}),
                (hide_and_seek_v1, {"random_doors": True, "n_hiders": 3, "grab_joint": "pivot"}),
                (hide_and_seek_v1, {"layout": "rooms", "grab_joint": "pivot"}))  # fmt: skip
    for module, kwargs in variants:
        env = module.parallel_env(**kwargs)
        play_checking_actions(env, 3, [FortBuildingHiders(env), RaidingSeekers(env)], kwargs)


def test_navigator_walks_straight_where_walls_allow_and_through_the_door():
    """The builders' any-angle paths: straight when clear, through the door otherwise, and
    shorter than the 4-connected cell path they straighten (which costs up to 40% more steps)."""
    from policies.hide_and_seek.plank_handling import Navigator, segment_clear

    env = hide_and_seek_v1.parallel_env()
    env.reset(seed=0)
    walls = env.arena.static_boxes
    navigator = Navigator(env.plan, walls, margin=0.33)
    assert np.allclose(navigator.waypoint((8.5, 8.5), (10.5, 3.5)), (10.5, 3.5))  # open floor: straight there
    start, goal = np.array([11.5, 11.5]), np.array([1.5, 1.5])  # far corner to the room's far corner
    first = navigator.waypoint(start, goal)
    assert not np.allclose(first, goal) and segment_clear(start, first, walls, 0.33)
    length = navigator.length(start, goal)
    assert float(np.hypot(*(goal - start))) < length < 0.9 * float(np.abs(goal - start).sum())


def plank_between(seekers):
    """A hider just behind a plank it has locked, in an open 8 x 5 m floor; a seeker 3 m off on the
    plank's other side, facing it: whether the seeker sees the hider at each of 40 play steps."""
    import math

    env = hide_and_seek_v1.parallel_env(layout=["........"] * 5, n_hiders=1, n_seekers=1, n_boxes=1, prep_fraction=0.0,
                                        max_cycles=200, box_spawn="plan", hider_spawn="plan")  # fmt: skip
    observations, _ = env.reset(seed=0, options={
        "agent_positions": {"hider_0": (4.65, 2.5), "seeker_0": (1.0, 2.5)},
        "agent_headings": {"hider_0": math.pi, "seeker_0": 0.0},
        "box_positions": [(4.0, 2.5)], "box_angles": [math.pi / 2],
    })  # fmt: skip
    seeker, seen = seekers(env), []
    for step in range(40):
        actions = seeker.act(observations)
        actions["hider_0"] = np.array([1, 1, 1, 0, LOCK]) if step == 0 else IDLE  # lock the plank, then stand still
        observations, *_ = env.step(actions)
        seen.append(bool(env.sees_agents[1, 0]))
    assert env.box_locks == ["hider"]
    return seen


def test_raiders_around_boxes_walk_round_a_plank_the_plan_raiders_press_on():
    """The plan's raiders take the straight way (no walls in it), meet the plank and press on it,
    never seeing the hider behind; the raiders that path round boxes go past its end and see
    the hider within a few steps, and keep it in sight."""
    assert not any(plank_between(RaidingSeekers))
    seen = plank_between(RaidingAroundBoxes)
    assert seen.index(True) <= 12
    assert sum(seen) >= 25


def test_raiders_around_boxes_are_stopped_by_a_fort_only():
    """On the default quadrant (seeds 1000-1011) the fort builders still keep these raiders out
    where the door is locked when preparation ends; hiders that only hide, and random ones, are
    found at least as well as by the plan's raiders."""
    fractions, forts = played(FortBuildingHiders, RaidingAroundBoxes, 12, seed=1000)
    locked = [f for f, fort in zip(fractions, forts) if fort]
    assert len(locked) >= 4 and min(locked) >= 0.95
    around, _ = hidden(HidingHiders, RaidingAroundBoxes, 8, hider_spawn="room")
    plan, _ = hidden(HidingHiders, RaidingSeekers, 8, hider_spawn="room")
    assert around <= plan + 0.05 and around < 0.6


def test_raiders_around_boxes_play_every_variant_with_valid_actions():
    """The generated 'rooms' plans, random doors, v0's thick walls and square boxes, no boxes at all:
    full episodes of valid seeker actions (the fine grid is built from each reset's walls)."""
    variants = ((hide_and_seek_v1, {"layout": "rooms"}), (hide_and_seek_v1, {"random_doors": True, "n_hiders": 3}),
                (hide_and_seek_v0, {"max_cycles": 60}), (hide_and_seek_v1, {"n_boxes": 0}))  # fmt: skip
    for module, kwargs in variants:
        env = module.parallel_env(**kwargs)
        hiders, seekers = RandomPolicy(env, seed=4), RaidingAroundBoxes(env)
        teams = [TeamPolicy({a: hiders if a.startswith("hider") else seekers for a in env.possible_agents})]
        for seed in (3, 4):  # a second reset: a new plan for 'rooms', new doors
            play_checking_actions(env, seed, teams, kwargs)


def test_raiders_reach_hiders_standing_in_a_wall_cell_of_the_plan():
    """With v1's thin walls an agent can stand in a wall cell of the plan (the 0.3 m wall runs along
    its centre line): here both hiders stand in the room's south-east corner, one in the east
    wall's cell and one in the south wall's, each a raider just across the wall outside. Raiders
    that took that cell for the goal drove straight at the hider and pressed on the wall for the
    whole episode (never seen, as the resumed emergence run's hiders found); they now take the
    free cell on the hider's side of the wall, go in by the door and see them."""
    from policies.hide_and_seek.plank_handling import free_cell_near

    env = hide_and_seek_v1.parallel_env(prep_fraction=0.0)
    observations, _ = env.reset(seed=0, options={
        "agent_positions": {"hider_0": (5.0, 4.6), "hider_1": (4.6, 5.0), "seeker_0": (6.3, 4.6), "seeker_1": (4.6, 6.3)},
        "box_positions": [(9.0, 9.0), (9.0, 10.5)], "box_angles": [0.0, 0.0],
    })  # fmt: skip
    walls = env.arena.static_boxes
    assert not env.plan.is_free((4, 5)) and free_cell_near(env.plan, (5.0, 4.6), walls) == (4, 4)  # the room's side
    assert free_cell_near(env.plan, (5.95, 4.6), walls) == (4, 6)  # the same wall cell, from outside
    raiders, seen = RaidingSeekers(env), []
    while env.agents:
        actions = {**raiders.act(observations), "hider_0": IDLE, "hider_1": IDLE}
        observations, *_ = env.step(actions)
        seen.append(bool(env.sees_agents[np.ix_(~env.is_hider, env.is_hider)].any()))
    assert seen.index(True) <= 15 and sum(seen) >= 60


def test_no_spot_in_the_room_hides_a_still_hider_from_either_raider():
    """A sweep for blind spots: a hider standing still anywhere in the quadrant's room (a 9 x 9
    grid of poses from wall to wall, the wall cells' strips included), the one raider starting
    outside, the planks out of the way: every pose is seen within 40 steps. Before the raiders
    were mended, 9 of a 6 x 6 sweep along the east and south walls were never seen."""
    spots = np.linspace(0.35, 5.0, 9)
    for raiders in (RaidingSeekers, RaidingAroundBoxes):
        env = hide_and_seek_v1.parallel_env(prep_fraction=0.0, n_hiders=1, n_seekers=1, max_cycles=40)
        blind = []
        for x in spots:
            for y in spots:
                observations, _ = env.reset(seed=0, options={
                    "agent_positions": {"hider_0": (x, y), "seeker_0": (8.5, 8.5)},
                    "box_positions": [(9.0, 2.0), (10.0, 4.0)], "box_angles": [0.0, 0.0],
                })  # fmt: skip
                seeker = raiders(env)
                while env.agents and not env.sees_agents[1, 0]:
                    observations, *_ = env.step({**seeker.act(observations), "hider_0": IDLE})
                if not env.sees_agents[1, 0]:
                    blind.append((round(float(x), 2), round(float(y), 2)))
        assert blind == [], (raiders.__name__, blind)



def test_frozen_seekers_make_no_plan_and_their_episodes_stay_the_same(monkeypatch):
    """In preparation the env idles every seeker whatever it asks, so the scripted seekers return
    IDLE without a path search; a team that plans through preparation (as before) asks for moves
    there, and still plays the same episode to the bit."""
    from envs import hide_and_seek_v2
    from policies.hide_and_seek import box_paths

    searches = {"preparation": 0}
    search = box_paths.dijkstra

    def counted(*args, **kwargs):
        searches["preparation"] += env.in_preparation
        return search(*args, **kwargs)

    monkeypatch.setattr(box_paths, "dijkstra", counted)

    def episode(plan_in_preparation):  # True: the old act(), planning every step
        seekers, rng, trace, moves_asked = RaidingAroundBoxes(env), np.random.default_rng(3), [], 0
        env.reset(seed=3)
        index = {a: i for i, a in enumerate(env.possible_agents)}
        while env.agents:
            actions = {a: rng.integers(0, [3, 3, 3, 2, 2]) for a in env.agents if a.startswith("hider")}
            mine = {a: None for a in env.agents if a.startswith("seeker")}
            if plan_in_preparation:  # what act() did before, every step: plan (and the env drops it in preparation)
                seekers._begin(mine)
                planned = {a: seekers._action(a, index[a]) for a in mine}
                moves_asked += env.in_preparation and sum(not np.array_equal(p, IDLE) for p in planned.values())
                actions.update(planned)
            else:
                chosen = seekers.act(mine)
                if env.in_preparation:
                    assert all(np.array_equal(a, IDLE) for a in chosen.values())
                actions.update(chosen)
            env.step(actions)
            trace.append(np.concatenate([env.agent_positions.ravel(), env.agent_headings, env.box_positions.ravel()]))
        return np.array(trace), moves_asked

    env = hide_and_seek_v2.parallel_env(hider_room_probability=1.0)
    planned, moves_asked = episode(plan_in_preparation=True)
    assert moves_asked > 0 and searches["preparation"] > 0  # the old way planned moves the env dropped
    searches["preparation"] = 0
    idle, _ = episode(plan_in_preparation=False)
    assert searches["preparation"] == 0
    assert planned.shape == idle.shape and np.array_equal(planned, idle)
