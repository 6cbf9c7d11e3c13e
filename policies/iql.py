"""Independent tabular Q-learners: one Q table per agent, the textbook exploration strategies.

Each agent keeps its own table ``Q[s, a]`` over a discrete state read from
its observation (:mod:`policies.encoders`) and learns by Q-learning, TD(0)::

    Q(s, a) <- Q(s, a) + alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))

(the bootstrap term is dropped when the agent *terminates*; a truncation
keeps it, since the state still has a future). The other agents are part
of each learner's environment: that is what "independent" means.

Exploration, chosen by ``exploration``:

- ``"epsilon"``: epsilon-greedy, epsilon decaying linearly from
  ``epsilon_start`` to ``epsilon_end`` over ``epsilon_decay_steps`` agent-steps.
- ``"optimistic"``: greedy on a table initialised to ``optimistic_value``
  (above any achievable value), so untried actions look best until tried.
- ``"ucb"``: greedy on ``Q(s, a) + ucb_c * sqrt(ln N(s) / N(s, a))``, the
  confidence bound growing for rarely tried actions (untried ones first).
"""

from __future__ import annotations

import inspect
import io
import json
import os
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from marl.progress import tqdm

from marl.files import write_atomic
from marl.validation import check_integer_at_least, check_number
from policies.base import Policy, check_policy_file
from policies.encoders import encoder_for_env, encoder_from_dict
from policies.training import tensorboard_writer

EXPLORATIONS = ("epsilon", "optimistic", "ucb")


@dataclass(frozen=True)
class IQLConfig:
    """Hyper-parameters of the independent Q-learners.

    alpha: learning rate in (0, 1]; with ``alpha_schedule="visits"`` the floor of the schedule.
    alpha_schedule: ``"constant"`` (always ``alpha``) or ``"visits"``: ``max(alpha,
        N(s, a) ** -alpha_power)`` after the N-th visit of (s, a), a Robbins-Monro
        step that averages noisy slip outcomes early and settles at ``alpha``.
    alpha_power: exponent of the visits schedule, in (0.5, 1].
    gamma: discount in [0, 1]. The default 0.99 matters on big floors: at 0.95 a delivery
        50 steps away is worth barely more than standing still, and the greedy policy stalls.
    exploration: one of ``epsilon``, ``optimistic``, ``ucb``.
    epsilon_start, epsilon_end: the epsilon-greedy schedule's ends, in [0, 1].
    epsilon_decay_steps: agent-steps over which epsilon decays linearly (>= 1).
    optimistic_value: initial Q value for ``optimistic`` (0 is used otherwise).
    ucb_c: width of the confidence bonus for ``ucb`` (> 0).
    n_envs: arenas stepped together when the env has a batched vector env (agent i of every
        arena learns into agent i's table, so each table gets ``n_envs`` transitions a step).
    """

    alpha: float = 0.05
    alpha_schedule: str = "visits"
    alpha_power: float = 0.7
    gamma: float = 0.99
    exploration: str = "epsilon"
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_decay_steps: int = 50_000
    optimistic_value: float = 2.0
    ucb_c: float = 0.3
    n_envs: int = 16

    def __post_init__(self) -> None:
        if self.alpha_schedule not in ("constant", "visits"):
            raise ValueError(f"alpha_schedule: must be 'constant' or 'visits', got {self.alpha_schedule!r}")
        if not 0.5 < self.alpha_power <= 1.0:
            raise ValueError(f"alpha_power: must lie in (0.5, 1], got {self.alpha_power!r}")
        if self.exploration not in EXPLORATIONS:
            raise ValueError(f"exploration: must be one of {list(EXPLORATIONS)}, got {self.exploration!r}")
        for name, low, high in (("alpha", 1e-9, 1), ("gamma", 0, 1), ("epsilon_start", 0, 1), ("epsilon_end", 0, 1)):
            check_number(name, getattr(self, name), low, high)
        check_integer_at_least("epsilon_decay_steps", self.epsilon_decay_steps, 1)
        check_integer_at_least("n_envs", self.n_envs, 1)
        if not self.ucb_c > 0:
            raise ValueError(f"ucb_c: must be > 0, got {self.ucb_c!r}")

    def epsilon(self, step: int) -> float:
        frac = min(step / self.epsilon_decay_steps, 1.0)
        return self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)


class IndependentQ(Policy):
    """One tabular Q-learner per agent of a discrete-action env."""

    algo = "iql"

    def __init__(self, agents: list[str], encoder, action_shape, config: IQLConfig | None = None, seed: int = 0):
        """``action_shape``: n for ``Discrete(n)``, or the ``nvec`` of a ``MultiDiscrete``
        (its joint actions are numbered in C order, one table column each)."""
        self.agents = list(agents)
        self.encoder = encoder
        self.action_shape = tuple(int(n) for n in np.atleast_1d(action_shape))
        self.n_actions = int(np.prod(self.action_shape))
        self.config = config or IQLConfig()
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        initial = self.config.optimistic_value if self.config.exploration == "optimistic" else 0.0
        shape = (len(self.agents), encoder.n_states, self.n_actions)
        self.q = np.full(shape, initial, dtype=np.float64)
        self.counts = np.zeros(shape, dtype=np.int64)
        self.steps = 0  # agent-steps learned from, drives the epsilon schedule
        self._row = {agent: i for i, agent in enumerate(self.agents)}

    @classmethod
    def for_env(cls, env, config: IQLConfig | None = None, seed: int = 0, **encoder_kwargs) -> "IndependentQ":
        space = env.action_space(env.possible_agents[0])
        shape = getattr(space, "nvec", getattr(space, "n", None))
        if shape is None:
            raise ValueError(f"env: IndependentQ needs Discrete or MultiDiscrete actions, the env has {space}")
        return cls(env.possible_agents, encoder_for_env(env, **encoder_kwargs), shape, config, seed)

    # --- acting -------------------------------------------------------------------------

    def _states(self, observations: dict) -> tuple[np.ndarray, np.ndarray]:
        names = list(observations)
        rows = np.array([self._row[a] for a in names])
        states = self.encoder.encode(np.stack([observations[a] for a in names]))
        return rows, states

    def act(self, observations, deterministic: bool = True):
        """Greedy actions (ties to the lowest action index); ``deterministic=False`` explores."""
        rows, states = self._states(observations)
        if deterministic:
            actions = self.q[rows, states].argmax(axis=1)
        else:
            actions = self._explore(rows, states)
        return {agent: self._to_env_action(a) for agent, a in zip(observations, actions)}

    def _to_env_action(self, index: int):
        if len(self.action_shape) == 1:
            return int(index)
        return np.array(np.unravel_index(int(index), self.action_shape), dtype=np.int64)

    def _to_index(self, action) -> int:
        if len(self.action_shape) == 1:
            return int(action)
        return int(np.ravel_multi_index(tuple(int(v) for v in np.asarray(action)), self.action_shape))

    def _greedy_random_ties(self, values: np.ndarray) -> np.ndarray:
        best = values >= values.max(axis=1, keepdims=True) - 1e-12
        noise = self.rng.random(values.shape)
        return np.where(best, noise, -1.0).argmax(axis=1)

    def _explore(self, rows: np.ndarray, states: np.ndarray) -> np.ndarray:
        cfg = self.config
        q = self.q[rows, states]
        if cfg.exploration == "epsilon":
            greedy = self._greedy_random_ties(q)
            explore = self.rng.random(len(rows)) < cfg.epsilon(self.steps)
            return np.where(explore, self.rng.integers(0, self.n_actions, len(rows)), greedy)
        if cfg.exploration == "optimistic":
            return self._greedy_random_ties(q)
        n_sa = self.counts[rows, states]
        n_s = n_sa.sum(axis=1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            bonus = cfg.ucb_c * np.sqrt(np.log(np.maximum(n_s, 1)) / n_sa)
        bonus[n_sa == 0] = np.inf  # every action once before any is repeated
        return self._greedy_random_ties(q + bonus)

    # --- learning -------------------------------------------------------------------------

    def update(self, observations, actions, rewards, next_observations, terminations) -> None:
        """One Q-learning step for every agent that acted."""
        rows, states = self._states(observations)
        names = list(observations)
        a = np.array([self._to_index(actions[n]) for n in names])
        r = np.array([float(rewards[n]) for n in names])
        next_states = self.encoder.encode(np.stack([next_observations[n] for n in names]))
        alive = 1.0 - np.array([float(terminations[n]) for n in names])
        self.update_batch(rows, states, a, r, next_states, alive)

    def update_batch(self, rows, states, actions, rewards, next_states, alive) -> None:
        """Q-learning on a batch of transitions: table ``rows[j]``, (``states[j]``, ``actions[j]``) ->
        ``next_states[j]`` with reward ``rewards[j]`` (``alive[j] = 0`` drops the bootstrap).

        Every transition's target is read from the tables as they were before the batch, and
        transitions that hit the same (table, state, action) add up their updates, as one
        mini-batch step (the same as one transition at a time when no entry repeats).
        """
        index = (rows, states, actions)
        target = rewards + self.config.gamma * alive * self.q[rows, next_states].max(axis=1)
        np.add.at(self.counts, index, 1)
        alpha = self.config.alpha
        if self.config.alpha_schedule == "visits":
            alpha = np.maximum(alpha, self.counts[index] ** -self.config.alpha_power)
        np.add.at(self.q, index, alpha * (target - self.q[index]))
        self.steps += len(rows)

    def learn(self, env, agent_steps: int, seed: int | None = None, progress: bool = True, on_episode=None) -> list[dict]:
        """Train on ``env`` for ``agent_steps`` more agent-steps; returns one record per finished episode.

        An episode left unfinished by one call continues in the next call on the
        same env (so training in chunks equals one long call); ``seed`` forces a
        fresh, seeded reset. ``on_episode(record)`` is called after each episode.
        """
        records: list[dict] = []
        target = self.steps + agent_steps
        bar = tqdm(total=agent_steps, desc="iql", unit="agent-step", disable=not progress)
        carry = getattr(self, "_carry", None)
        if seed is not None or carry is None or carry[0] is not env or not env.agents:
            observations, _ = env.reset(seed=seed)
            episode_return, episode_len = 0.0, 0
        else:
            _, observations, episode_return, episode_len = carry
        while self.steps < target:
            actions = self.act(observations, deterministic=False)
            next_obs, rewards, terms, truncs, infos = env.step(actions)
            self.update(observations, actions, rewards, next_obs, terms)
            bar.update(len(actions))
            episode_return += sum(rewards.values()) / len(rewards)
            episode_len += 1
            observations = next_obs
            if not env.agents:
                record = {"agent_steps": self.steps, "episode_return": episode_return, "episode_length": episode_len, "final_infos": infos}
                if hasattr(env, "kpis"):
                    record.update(env.kpis())
                records.append(record)
                bar.set_postfix(ret=f"{episode_return:.2f}")
                if on_episode is not None:
                    on_episode(record)
                observations, _ = env.reset()
                episode_return, episode_len = 0.0, 0
        self._carry = (env, observations, episode_return, episode_len)
        bar.close()
        return records

    def learn_vector(self, venv, agent_steps: int, seed: int | None = None, on_episode=None) -> list[dict]:
        """Train on a batched vector env (:class:`envs.vector.ArenaVectorEnv`) for ``agent_steps``
        more agent-steps: slot ``k * N + i`` is agent i of arena k and learns into agent i's table.

        Like :meth:`learn`, an episode left unfinished continues in the next call on the same
        vector env; ``seed`` forces a fresh reset (arena k seeded ``seed + k``). Truncated
        transitions bootstrap from the episode's final observation (``infos["final_obs"]``).
        Exactly ``agent_steps`` transitions are learned from: of a last step that would pass
        the budget, only the first slots' transitions are.
        """
        n = venv.agents_per_arena
        rows = np.tile(np.array([self._row[a] for a in venv.possible_agents]), venv.num_arenas)
        carry = getattr(self, "_vector_carry", None)
        if seed is not None or carry is None or carry[0] is not venv:
            observations, _ = venv.reset(seed=seed)
        else:
            observations = carry[1]
        records: list[dict] = []
        target = self.steps + agent_steps
        states = self.encoder.encode(observations)
        while self.steps < target:
            actions = self._explore(rows, states)
            env_actions = actions if len(self.action_shape) == 1 else np.stack(np.unravel_index(actions, self.action_shape), axis=1)
            next_obs, rewards, terminations, _, infos = venv.step(env_actions)
            next_states = self.encoder.encode(next_obs)
            ended = infos.get("_final_obs")
            landing = next_states  # where each transition landed: the next state, or a finished episode's last
            if ended is not None:
                landing = next_states.copy()
                landing[ended] = self.encoder.encode(np.stack(infos["final_obs"][ended]))
            take = slice(0, min(len(rows), target - self.steps))
            self.update_batch(rows[take], states[take], actions[take], rewards[take], landing[take], 1.0 - terminations[take])
            states = next_states
            observations = next_obs
            if ended is not None:
                for start in np.flatnonzero(ended[::n]).tolist():
                    finals = infos["final_info"][start * n : (start + 1) * n]
                    record = {"agent_steps": self.steps, "episode_return": finals[0]["episode_return"],
                              "episode_length": finals[0]["episode_length"],
                              "final_infos": dict(zip(venv.possible_agents, finals)), **finals[0].get("kpis", {})}  # fmt: skip
                    records.append(record)
                    if on_episode is not None:
                        on_episode(record)
        self._vector_carry = (venv, observations)
        return records

    def mismatch(self, env) -> str | None:
        if list(env.possible_agents) != self.agents:
            return f"the policy has {len(self.agents)} agents {self.agents}, the env {len(env.possible_agents)} {list(env.possible_agents)}"
        saved = self.encoder.to_dict()
        # The encoder's own options (occupancy bits, grid size) as saved; the rest must follow from the env.
        options = [p for p in inspect.signature(type(self.encoder).for_env).parameters if p not in ("cls", "env")]
        try:
            fits = encoder_for_env(env, **{k: saved[k] for k in options if k in saved}).to_dict()
        except ValueError as error:
            return str(error)
        if fits != saved:
            changed = sorted(k for k in set(fits) | set(saved) if fits.get(k) != saved.get(k))
            return f"the policy's state encoder does not fit the env (it differs in {changed}: another layout or observation)"
        return None

    def greedy_actions(self, agent: str | None = None) -> np.ndarray:
        """The greedy action of every state for one agent (default: the first)."""
        return self.q[self._row[agent or self.agents[0]]].argmax(axis=1)

    # --- persistence --------------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> Path:
        meta = {
            "algo": self.algo,
            "agents": self.agents,
            "action_shape": list(self.action_shape),
            "config": asdict(self.config),
            "encoder": self.encoder.to_dict(),
            "seed": self.seed,
            "steps": self.steps,
            "rng_state": self.rng.bit_generator.state,
        }

        def write(tmp: Path) -> None:
            with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
                z.writestr("meta.json", json.dumps(meta, indent=2))
                for name, array in (("q.npy", self.q), ("counts.npy", self.counts)):
                    buf = io.BytesIO()
                    np.save(buf, array)
                    z.writestr(name, buf.getvalue())

        return write_atomic(path, write)

    @classmethod
    def load(cls, path: str | os.PathLike, **kwargs) -> "IndependentQ":
        path = check_policy_file(path, "policy")
        try:
            with zipfile.ZipFile(path) as z:
                meta = json.loads(z.read("meta.json"))
                q = np.load(io.BytesIO(z.read("q.npy")))
                counts = np.load(io.BytesIO(z.read("counts.npy")))
            policy = cls(meta["agents"], encoder_from_dict(meta["encoder"]), meta["action_shape"], IQLConfig(**meta["config"]), meta["seed"])
            rng_state, steps = meta["rng_state"], int(meta["steps"])
        except (zipfile.BadZipFile, KeyError, TypeError, ValueError, OSError) as error:
            raise ValueError(f"policy: {str(path)!r} is not a readable IndependentQ file ({type(error).__name__}: {error})") from None
        if q.shape != policy.q.shape or counts.shape != policy.q.shape:
            wrong = q.shape if q.shape != policy.q.shape else counts.shape  # (the one that differs: counts may)
            raise ValueError(f"policy: {str(path)!r} holds tables of shape {wrong}, expected {policy.q.shape}")
        policy.q, policy.counts, policy.steps = q, counts, steps
        policy.rng.bit_generator.state = rng_state  # resume explores exactly as it would have
        return policy


class IQLLearner:
    """The :class:`~policies.base.Learner` of independent Q-learners: one env, chunks of small pieces."""

    def __init__(self, spec, run, checkpoint: Path | None):
        config = IQLConfig(**spec.algo_config)
        vector_env_fn = spec.vector_env_fn()
        # The batched vector env when the env has one (arrays, no per-agent dicts), else the env itself.
        self.venv = vector_env_fn(config.n_envs) if vector_env_fn is not None else None
        self.env = self.venv.envs[0] if self.venv is not None else spec.env_fn(train=True)()
        if checkpoint is not None:
            self.policy = IndependentQ.load(checkpoint)
        else:
            self.policy = IndependentQ.for_env(self.env, config, seed=spec.seed)
        # A resumed run reseeds its env from the seed and the steps done, so it is reproducible too.
        self._seed = spec.seed if checkpoint is None else spec.seed + self.policy.steps
        self.writer = tensorboard_writer(run.tensorboard / spec.algo)

    @staticmethod
    def steps_granularity(spec) -> int:
        """Every agent acts on every env step: agent-steps come in multiples of the agent count."""
        return len(spec.env_fn()().possible_agents)

    @property
    def agent_steps(self) -> int:
        return self.policy.steps

    def train_chunk(self, agent_steps: int, curve, bar) -> None:
        def on_episode(record):
            curve.add(record["agent_steps"], record["episode_return"], record["final_infos"])
            bar.set_postfix(curve.postfix())

        target = self.policy.steps + agent_steps
        # Small pieces, so the bar moves smoothly; whole vector steps but for the very last one.
        piece_size = 2_000 if self.venv is None else max(1, 2_000 // self.venv.num_envs) * self.venv.num_envs
        while self.policy.steps < target:
            before = self.policy.steps
            piece = min(piece_size, target - self.policy.steps)
            if self.venv is not None:
                self.policy.learn_vector(self.venv, piece, seed=self._seed, on_episode=on_episode)
            else:
                self.policy.learn(self.env, piece, seed=self._seed, progress=False, on_episode=on_episode)
            self._seed = None
            bar.update(self.policy.steps - before)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
