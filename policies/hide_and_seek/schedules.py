"""The SB3 callback of the self-play recipe (:mod:`policies.hide_and_seek.selfplay`): the entropy,
learning-rate and curriculum schedules (a linear curriculum on a clock, or the success-gated
ladder of :mod:`policies.hide_and_seek.ladder`), the opponent pools' draws and snapshots, and one
record of emergence figures per finished episode."""

from __future__ import annotations

import time

import numpy as np

from policies.hide_and_seek.selfplay import EPISODE_FIGURES, SelfPlayConfig, _linear, hider_pool, seeker_pool, standardise_groups


def schedules(config: SelfPlayConfig, total_steps: int, records: list, bar=None, vec_envs=(), clock: int = 0,
              next_snapshot: int | None = None, ladder=None, cpu_seconds: float = 0.0):
    """The SB3 callback of the recipe (see the module docstring); ``records`` collects one dict per episode.

    The entropy bonus and the learning rate follow the agent-steps done out of ``total_steps``,
    however many ``learn()`` calls that takes (SB3's own progress, which its learning-rate
    schedule reads, restarts at each call: until 2026-12-23 the emergence runs, trained in 1M
    chunks, annealed the rate within each chunk and so trained at about ``final_learning_rate``
    from the second chunk on).

    The curriculum follows the callback's ``clock`` (agent-steps; ``clock`` to resume from): it
    advances with training, only while ``config.curriculum_gate`` is open; each record carries it
    (``curriculum_clock``).

    ``vec_envs``: the envs whose knobs the curriculum sets (:func:`base_envs` of the training env;
    their knobs are set on each directly, which reaches the arenas of the batched vector env and
    the copies SuperSuit holds alike). A finished episode is read from the final info of its
    arena's first slot (the vector env's ``final_info``, SB3's info of that slot).

    With ``config.pool_share``, the training env's :func:`hider_pool`: the callback snapshots
    the learner into it every ``config.pool_snapshot_every`` agent-steps, draws its
    opponents each rollout, leaves its replaced slots out of the rollout buffer, and records
    who played each episode's hiders (``hider_opponent``). The callback's ``next_snapshot`` is the
    agent-step of the next snapshot (``next_snapshot`` to resume from; None: ``pool_snapshot_every``
    after the first ``learn()`` call's start), so a resumed training keeps the cadence.

    With ``config.ladder``, the curriculum arenas play the rung of a
    :class:`policies.hide_and_seek.ladder.Ladder` (``ladder`` to resume from; None: a new one at
    its first rung, the callback's ``ladder``), which every finished curriculum episode moves on
    its hiders' success; ``cpu_seconds``: the training's CPU time before this callback (a resume's),
    so the ladder's events say when in CPU time each rung was held. With ``config.seeker_pool_share``
    the training env's :func:`seeker_pool` plays the seekers of some curriculum arenas (snapshots
    of the learner taken with the hider pool's cadence, and scripted seekers); each record says
    who (``seeker_opponent``) and its rung (``rung``).
    """
    from stable_baselines3.common.callbacks import BaseCallback

    from policies.hide_and_seek.ladder import LEARNER_SEEKERS, Ladder, Rung
    from policies.hide_and_seek.opponent_pool import LEARNER

    if config.ladder is not None and ladder is None:
        ladder = Ladder([Rung.from_json(r) for r in config.ladder], *config.ladder_gate)
    cpu_start = time.process_time()
    n_agents = len(vec_envs[0].possible_agents) if vec_envs else 1

    gate = config.curriculum_gate
    # Where the curriculum ends: the default game, the ladder's last rung.
    end = config.knobs_at(1.0) if ladder is None else ladder.rungs[-1].values()
    n_arenas = len(vec_envs)

    class Schedules(BaseCallback):
        def _on_training_start(self) -> None:
            if not hasattr(self, "_set_on"):  # the first learn() call (later ones continue the same training)
                self._last_steps = self.num_timesteps
                # Per arena: whether the knobs set last / those of the episode in play are the curriculum's.
                self._set_on = [k < n_arenas - config.pool_arenas for k in range(n_arenas)]
                self._in_play = list(self._set_on)
                if self.next_snapshot is None:
                    self.next_snapshot = self.num_timesteps + config.pool_snapshot_every
                self.pool = hider_pool(self.training_env) if config.pool_arenas else None
                if config.pool_arenas and self.pool is None:
                    raise ValueError("pool_share: the training env has no HiderPool (build it with selfplay_model)")
                self.seekers = seeker_pool(self.training_env) if config.seeker_pool_arenas else None
                if config.seeker_pool_arenas and self.seekers is None:
                    raise ValueError("seeker_pool_share: the training env has no SeekerPool (build it with selfplay_model)")
                self._rung_set = self._rung()  # the ladder's rung when the knobs were set last
                # The first episodes began before any knob was set (the envs' own defaults): no rung's.
                self._rung_in_play = [-1] * n_arenas

        def _curriculum_arenas(self) -> int:
            # The default-game arenas join once the clock has run a while: with them from the start,
            # no fort ever took off (docs/experiments/2026-12-emergence.md).
            return config.curriculum_arenas if self.clock >= max(1, config.default_game_clock) else n_arenas

        def _rung(self) -> int:
            return -1 if self.ladder is None else self.ladder.position

        def _gate_open(self) -> bool:
            if gate is None:
                return True
            key, threshold, episodes = gate
            recent = [r[key] for r in records[-4 * int(episodes) :] if r["curriculum_arena"]][-int(episodes) :]
            return len(recent) == int(episodes) and float(np.mean(recent)) >= threshold

        def _on_rollout_start(self) -> None:
            done = self.num_timesteps / max(1, total_steps)
            if self._gate_open():
                self.clock += self.num_timesteps - self._last_steps
            self._last_steps = self.num_timesteps
            self._step_groups: list = []  # advantage_groups: per step of the rollout, each arena's _in_play
            self.model.ent_coef = _linear(config.ent_coef, config.final_ent_coef, done)
            # The learning rate follows the budget too: SB3's own progress restarts at every learn()
            # call, so a training in chunks would anneal it within each chunk instead.
            rate = config.learning_rate_at(done)
            self.model.lr_schedule = lambda _progress_remaining: rate
            self._knobs = config.knobs_at(self.clock / max(1, total_steps)) if self.ladder is None else self.ladder.knobs()
            # The pool's arenas (the last ones) play the default game from the first step.
            self._set_on = [k < min(self._curriculum_arenas(), n_arenas - config.pool_arenas) for k in range(n_arenas)]
            pools = [pool for pool in (self.pool, self.seekers) if pool is not None]
            if pools and self.num_timesteps >= self.next_snapshot:
                for pool in pools:
                    pool.snapshot(self.model)
                self.next_snapshot += config.pool_snapshot_every
            for pool in pools:
                pool.draw()
            self._rung_set = self._rung()
            for env, on in zip(vec_envs, self._set_on):
                for name, value in (self._knobs if on else end).items():
                    setattr(env, name, value)
            self.logger.record("schedule/ent_coef", self.model.ent_coef)
            self.logger.record("schedule/learning_rate", rate)
            self.logger.record("schedule/curriculum_clock", self.clock)
            if self.ladder is not None:
                self.logger.record("schedule/rung", self.ladder.position)
            for name, value in self._knobs.items():
                self.logger.record(f"schedule/{name}", value)

        def _on_step(self) -> bool:
            if bar is not None:
                bar.update(self.training_env.num_envs)
            dones, infos = self.locals["dones"], self.locals["infos"]
            if config.advantage_groups:
                self._step_groups.append(list(self._in_play))  # the step belongs to the episode in play
            if self.pool is not None or self.seekers is not None:
                replaced = [pool.replaced for pool in (self.pool, self.seekers) if pool is not None]
                self.model.rollout_buffer.leave_out(np.logical_or.reduce(replaced))
            for start in np.flatnonzero(dones[::n_agents]).tolist():
                info = infos[start * n_agents]
                # The knobs the episode was played with (the batched env's final info says; else the schedule's).
                on = self._in_play[start] if start < n_arenas else True
                rung = self._rung_in_play[start] if start < n_arenas else self._rung()
                if start < n_arenas:
                    self._in_play[start] = self._set_on[start]  # the arena's next episode began with the knobs set last
                    self._rung_in_play[start] = self._rung_set if self._set_on[start] else -1
                record = {"agent_steps": int(self.num_timesteps), "curriculum_clock": int(self.clock),
                          "curriculum_arena": on, **(self._knobs if on else end), **info.get("knobs", {})}  # fmt: skip
                if self.pool is not None:
                    record["hider_opponent"] = self.pool.finished_against(start)
                if self.seekers is not None:
                    record["seeker_opponent"] = self.seekers.finished_against(start)
                if self.ladder is not None:
                    record["rung"] = rung
                record.update({key: float(read(info)) for key, read in EPISODE_FIGURES.items()})
                records.append(record)
                if self.ladder is not None and on and record.get("hider_opponent", LEARNER) == LEARNER:
                    group = LEARNER_SEEKERS if record.get("seeker_opponent", LEARNER) == LEARNER else record["seeker_opponent"]
                    moved = self.ladder.observe(rung, group, record["hidden_fraction"], self.num_timesteps,
                                                cpu_seconds + time.process_time() - cpu_start, fort=record["fort"])  # fmt: skip
                    if moved and bar is not None:
                        bar.write(f"ladder: {moved} to rung {self.ladder.position} ({self.ladder.rung.name}) at {self.num_timesteps:,} agent-steps")
                opponent, seekers = record.get("hider_opponent", LEARNER), record.get("seeker_opponent", LEARNER)
                group = "episode" if opponent == LEARNER else f"episode_{opponent}_hiders"
                group = group if seekers == LEARNER else f"episode_{seekers}_seekers"
                for key, value in record.items():
                    if key not in ("agent_steps", "hider_opponent", "seeker_opponent"):
                        self.logger.record_mean(f"{group}/{key}", value)
                if bar is not None:
                    recent = records[-20:]
                    bar.set_postfix({k: f"{np.mean([r[k] for r in recent]):.2f}" for k in ("hider_return", "hidden_fraction", "fort")}, refresh=False)
            return True

        def _on_rollout_end(self) -> None:
            if config.advantage_groups and self._step_groups:
                standardise_groups(self.model.rollout_buffer.advantages, np.array(self._step_groups), n_agents)

    callback = Schedules()
    callback.clock = int(clock)
    callback.next_snapshot = None if next_snapshot is None else int(next_snapshot)
    callback.ladder = ladder
    return callback
