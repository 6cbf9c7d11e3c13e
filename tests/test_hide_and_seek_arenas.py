"""Hide-and-seek's one step pipeline (envs/hide_and_seek/arenas.py): the parallel env is a batch of one;
the grab and lock rules, tested numpy over all arenas, decide as the per-arena Python rules did
(kept here as the reference) on random states; the numpy twins play as the compiled kernels; a
pickled env plays as the original."""

import math
import pickle

import numpy as np
import pytest

from envs import hide_and_seek_v0, hide_and_seek_v1
from envs.hide_and_seek.actions import LOCK, UNLOCK
from envs.hide_and_seek.arenas import HideAndSeekArenas
from envs.hide_and_seek.tools import SETTLED


class PerArenaRules:
    """The grab / lock rules as they ran before the batch, one arena at a time on plain Python lists
    (the env's ``_use_tools`` and the old ``BoxTools``), on arena k of a batch (its rows, in place)."""

    def __init__(self, batch: HideAndSeekArenas, k: int):
        rows = batch.rows(k)
        self.config, self._spec, self.arena = batch.config, batch.config.agent_spec, batch.arenas[k]
        self._team, self._box_state = batch.team, batch.box_state[k]
        self._positions, self._sees_boxes = batch.agent_state[k, :, :2], batch.sees_boxes[rows]
        self._holding, self._lock_team, self._grab_joints = batch.holding[k], batch.lock_team[k], batch.grab_joints[k]
        self._grabs, self._locks, self._unlocks = batch.grabs[k], batch.locks[k], batch.unlocks[k]
        self._unlock_progress = batch.unlock_progress[k].tolist()
        self._unlock_target = [t if t >= 0 else None for t in batch.unlock_target[k].tolist()]
        self._lock_pressed = batch.lock_pressed[k].tolist()
        self.batch, self.k = batch, k

    def write_back(self) -> None:
        b, k = self.batch, self.k
        b.unlock_progress[k] = self._unlock_progress
        b.unlock_target[k] = [-1 if t is None else t for t in self._unlock_target]
        b.lock_pressed[k] = self._lock_pressed

    def use_tools(self, commands: np.ndarray) -> None:
        values, grab = commands[:, 4].tolist(), (commands[:, 3] == 1).tolist()
        lock = [v == 1 for v in values]
        wants = [g and h < 0 for g, h in zip(grab, self._holding.tolist())]
        if self.config.lock_rule == "toggle":
            presses = [now and not before for now, before in zip(lock, self._lock_pressed)]
            asking = [p or w for p, w in zip(presses, wants)]
            near = self._reachable_boxes(asking) if True in asking else None
            if near is not None and True in presses:
                self._toggle_locks(presses, near)
        else:
            asking = [v != 0 or w for v, w in zip(values, wants)]
            near = self._reachable_boxes(asking) if True in asking else None
            self._hold_locks(values, near)
        self._lock_pressed = lock
        self._grab(grab, wants, near)

    def _reachable_boxes(self, who):
        reach, radius = self.config.grab_reach, self._spec.radius
        boxes, half, sees = self._box_state.tolist(), self.arena.box_half_extents.tolist(), self._sees_boxes.tolist()
        out = []
        for i, (x, y) in enumerate(self._positions.tolist()):
            row = [math.inf] * len(boxes)
            if who[i]:
                for k, ((bx, by, _, _, angle), (hx, hy)) in enumerate(zip(boxes, half)):
                    if sees[i][k]:
                        c, s = math.cos(angle), math.sin(angle)
                        dx, dy = x - bx, y - by
                        qx = abs(dx * c + dy * s) - hx
                        qy = abs(-dx * s + dy * c) - hy
                        gap = math.hypot(max(qx, 0.0), max(qy, 0.0)) - radius
                        if gap <= reach:
                            row[k] = gap
            out.append(row)
        return out

    @staticmethod
    def _nearest(row, allowed=None):
        best, box = math.inf, None
        for k, gap in enumerate(row):
            if gap < best and (allowed is None or allowed[k]):
                best, box = gap, k
        return box

    def _set_lock(self, box, team):
        self._lock_team[box] = team
        self._locks[team] += 1
        self.arena.freeze_box(box, rigid=self.config.rigid_locks)
        for j in np.flatnonzero(self._holding == box).tolist():
            self._release(j)

    def _clear_lock(self, box):
        self._unlocks[int(self._lock_team[box])] += 1
        self._lock_team[box] = -1
        self.arena.unfreeze_box(box)

    def _lockable(self, box):
        return not self.config.rigid_locks or self.arena.box_wall_overlap(box) <= SETTLED

    def _toggle_locks(self, presses, near):
        changed = set()
        for i, pressed in enumerate(presses):
            if not pressed or not near[i]:
                continue
            box = self._nearest(near[i])
            if box is None or box in changed:
                continue
            team = int(self._team[i])
            if self._lock_team[box] < 0:
                if self._lockable(box):
                    self._set_lock(box, team)
                    changed.add(box)
            elif self._lock_team[box] == team:
                self._clear_lock(box)
                changed.add(box)

    def _hold_locks(self, lock, near):
        changed = set()
        for i, value in enumerate(lock):
            target = None
            if value == UNLOCK and near is not None:
                target = self._nearest(near[i], (self._lock_team == self._team[i]).tolist())
            if target is None or target != self._unlock_target[i]:
                self._unlock_progress[i] = 0
            self._unlock_target[i] = target
            if target is not None:
                self._unlock_progress[i] += 1
                if self._unlock_progress[i] >= self.config.unlock_steps and target not in changed:
                    self._clear_lock(target)
                    changed.add(target)
                    self._unlock_progress[i], self._unlock_target[i] = 0, None
            if value == LOCK and near is not None:
                box = self._nearest(near[i], (self._lock_team < 0).tolist())
                if box is not None and box not in changed and self._lockable(box):
                    self._set_lock(box, int(self._team[i]))
                    changed.add(box)

    def _grab(self, grab, wants, near):
        for i, (g, held) in enumerate(zip(grab, self._holding.tolist())):
            if held >= 0 and not g:
                self._release(i)
        if near is None or True not in wants:
            return
        free = (self._lock_team < 0).tolist()
        for i, want in enumerate(wants):
            if not want or self._holding[i] >= 0:
                continue
            box = self._nearest(near[i], free)
            if box is not None:
                torque = self.config.grab_torque if self.config.grab_joint == "weld" else None
                self._grab_joints[i] = self.arena.join_agent_to_box(i, box, self.config.grab_force, torque)
                self._holding[i] = box
                self._grabs[int(self._team[i])] += 1

    def _release(self, i):
        self.arena.remove_joints(self._grab_joints[i])
        self._grab_joints[i] = None
        self._holding[i] = -1


def _logged(batch: HideAndSeekArenas) -> list[list]:
    """Record every Pymunk verb the rules call on each arena, in order."""
    logs = [[] for _ in batch.arenas]
    for arena, log in zip(batch.arenas, logs):
        for name in ("freeze_box", "unfreeze_box", "join_agent_to_box", "box_wall_overlap"):
            verb = getattr(arena, name)
            setattr(arena, name, lambda *args, _verb=verb, _name=name, _log=log, **kw: _log.append((_name, args)) or _verb(*args, **kw))
        remove = arena.remove_joints
        arena.remove_joints = lambda joints, _remove=remove, _log=log, _a=arena: (
            _log.append(("remove_joints", tuple(_a.box_bodies.index(j.b) for j in joints))), _remove(joints))[1]
    return logs


def _random_scene(batch: HideAndSeekArenas, rng: np.random.Generator) -> None:
    """Agents and boxes close together (many within reach, some at exactly equal gaps), random sight,
    locks, grabs and unlock counters, made real in each arena's space (frozen boxes, grab joints)."""
    K, N, B, cfg = batch.n_arenas, batch.n_agents, batch.n_boxes, batch.config
    batch.agent_state[..., :2] = 5.0 + rng.uniform(-1.2, 1.2, (K, N, 2))
    batch.box_state[..., :2] = 5.0 + rng.uniform(-1.2, 1.2, (K, B, 2))
    batch.box_state[..., 4] = rng.choice([0.0, 0.5 * math.pi, rng.uniform(0, 2 * math.pi)], (K, B))
    for k in range(0, K, 3):  # boxes 0 and 1 mirrored about agent 0: equal gaps, the lower index wins
        offset = rng.uniform(0.4, 0.9)
        batch.box_state[k, 0, :2] = batch.agent_state[k, 0, :2] + (offset, 0.0)
        batch.box_state[k, 1, :2] = batch.agent_state[k, 0, :2] - (offset, 0.0)
        batch.box_state[k, :2, 4] = 0.0
    batch.sees_boxes[:] = rng.random(batch.sees_boxes.shape) < 0.8
    batch.sees_boxes[0 :: 3 * N, :2] = True  # agent 0 of the mirrored arenas sees both
    for k, arena in enumerate(batch.arenas):
        for b in range(B):
            if rng.random() < 0.4:
                batch.lock_team[k, b] = rng.integers(0, 2)
                arena.freeze_box(b, rigid=cfg.rigid_locks)
        for i in range(N):
            free = np.flatnonzero(batch.lock_team[k] < 0)
            if len(free) and rng.random() < 0.3:
                box = int(rng.choice(free))
                torque = cfg.grab_torque if cfg.grab_joint == "weld" else None
                batch.grab_joints[k][i] = arena.join_agent_to_box(i, box, cfg.grab_force, torque)
                batch.holding[k, i] = box
            own = np.flatnonzero(batch.lock_team[k] == batch.team[i])
            if len(own) and rng.random() < 0.5:
                batch.unlock_target[k, i] = rng.choice(own)
                batch.unlock_progress[k, i] = rng.integers(1, cfg.unlock_steps)
    batch.lock_pressed[:] = rng.random((K, N)) < 0.5


@pytest.mark.parametrize(
    "module, kwargs",
    [
        pytest.param(hide_and_seek_v1, {"n_boxes": 3}, id="v1-weld"),
        pytest.param(hide_and_seek_v1, {"n_boxes": 3, "grab_joint": "pivot", "unlock_steps": 2}, id="v1-pivot-quick-unlock"),
        pytest.param(hide_and_seek_v0, {"n_boxes": 3}, id="v0-rigid"),
        pytest.param(hide_and_seek_v0, {"n_boxes": 3, "rigid_locks": False}, id="v0-joint-locks"),
    ],
)
def test_the_vectorised_rules_decide_as_the_per_arena_rules_on_random_states(module, kwargs):
    K, steps = 12, 6
    fast, slow = module.vector_env(num_envs=K, **kwargs), module.vector_env(num_envs=K, **kwargs)
    fast.reset(seed=5), slow.reset(seed=5)
    a, b = fast._batch, slow._batch
    _random_scene(a, np.random.default_rng(1))
    _random_scene(b, np.random.default_rng(1))
    logs_a, logs_b = _logged(a), _logged(b)
    rng = np.random.default_rng(2)
    nvec = fast.single_action_space.nvec
    events = {"lock": 0, "unlock": 0, "grab": 0, "release": 0}
    for _ in range(steps):
        commands = rng.integers(0, nvec, (K, a.n_agents, 5))
        commands[..., 3] = rng.random(commands.shape[:2]) < 0.6
        commands[..., 4] = np.where(rng.random(commands.shape[:2]) < 0.5, nvec[4] - 1, commands[..., 4])
        a.use_tools(commands.copy())
        for k in range(K):
            rules = PerArenaRules(b, k)
            rules.use_tools(commands[k].copy())
            rules.write_back()
        for name in ("holding", "lock_team", "lock_pressed", "unlock_progress", "unlock_target", "grabs", "locks", "unlocks"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        assert logs_a == logs_b
        for log in logs_a:
            events["lock"] += sum(name == "freeze_box" for name, _ in log)
            events["unlock"] += sum(name == "unfreeze_box" for name, _ in log)
            events["grab"] += sum(name == "join_agent_to_box" for name, _ in log)
            events["release"] += sum(name == "remove_joints" for name, _ in log)
            log.clear()
        for log in logs_b:
            log.clear()
    assert all(events.values()), events  # every verb was exercised


def test_box_gaps_are_the_per_arena_rules_gaps_to_the_bit_and_the_pre_check_misses_none():
    vec = hide_and_seek_v1.vector_env(num_envs=9, n_boxes=3)
    vec.reset(seed=0)
    batch = vec._batch
    _random_scene(batch, np.random.default_rng(7))
    gaps = batch.box_gaps()
    every = [True] * batch.n_agents
    exact = np.array([PerArenaRules(batch, k)._reachable_boxes(every) for k in range(batch.n_arenas)])
    assert gaps.tolist() == exact.tolist()
    assert np.isfinite(exact).sum() > 20  # many boxes within reach
    mirrored = gaps[::3, 0, :2]
    assert np.isfinite(mirrored).all() and (mirrored[:, 0] == mirrored[:, 1]).all()  # ties, for the rules' tie-break
    batch.sees_boxes[:] = False
    assert batch.box_gaps() is None  # nothing seen: no rule can take or change a box


def test_the_parallel_env_is_a_batch_of_one_and_an_arena_of_a_vector_env_steps_with_it():
    env = hide_and_seek_v1.parallel_env(max_cycles=6)
    assert env._batch.n_arenas == 1
    vec = hide_and_seek_v1.vector_env(num_envs=3, max_cycles=6)
    assert all(e._batch is vec._batch for e in vec.envs) and [e._slot for e in vec.envs] == [0, 1, 2]
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="step the vector env"):
        vec.envs[1].step({a: np.array([1, 1, 1, 0, 0]) for a in vec.possible_agents})
    with pytest.raises(ValueError, match="joins a batch before its first reset"):
        env.reset(seed=0)
        env.attach(vec._batch, 0)


@pytest.mark.parametrize("module", [hide_and_seek_v0, hide_and_seek_v1])
def test_the_numpy_twins_of_a_batch_play_as_the_compiled_kernels(module):
    compiled = module.vector_env(num_envs=3, max_cycles=20, with_state=True)
    if not compiled.envs[0].use_compiled:
        pytest.skip("numba is not installed: only the numpy twins run")
    twins = module.vector_env(num_envs=3, max_cycles=20, with_state=True)
    twins.envs[0].use_compiled = False  # the switch of the whole batch
    assert not any(env.use_compiled for env in twins.envs)
    obs, _ = compiled.reset(seed=2)
    obs_twins, _ = twins.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(45):  # across two autoresets
        np.testing.assert_array_equal(obs, obs_twins)
        actions = rng.integers(0, compiled.single_action_space.nvec, (compiled.num_envs, 5))
        obs, rewards, *_ = compiled.step(actions)
        obs_twins, rewards_twins, *_ = twins.step(actions)
        assert rewards.tolist() == rewards_twins.tolist()


@pytest.mark.parametrize("module", [hide_and_seek_v0, hide_and_seek_v1])
def test_a_pickled_env_plays_as_the_original(module):
    """SuperSuit and multiprocessing copy envs by pickling, before their first reset. (Not mid-episode:
    pymunk cannot pickle a locked box's or a pinned seeker's joints, kinematic bodies both, as before.)"""
    env = module.parallel_env(max_cycles=40)
    copies = [pickle.loads(pickle.dumps(env))]
    for copy in copies:
        played = []
        for e in (env, copy):
            obs, _ = e.reset(seed=3)
            rng, seq = np.random.default_rng(0), [obs]
            while e.agents:
                seq.append(e.step({a: rng.integers(0, e.action_space(a).nvec) for a in e.agents})[:2])
            played.append(pickle.dumps(seq))
        assert played[0] == played[1]
