"""Behaviour cloning from scripted players: a warm start for the self-play recipe.

The self-play recipe (:mod:`policies.hide_and_seek.selfplay`) learns forts from scratch and, at this
machine's budget, plateaus well short of the scripted fort builders. A warm start answers
a different question than emergence does: once a network *has* the fort skill, does PPO
self-play keep it, and what do the seekers learn against it? So the two are reported apart,
and a warm-started run says so in its ``run.json``.

- :func:`collect_demonstrations` plays scripted teams (by default the fort builders against
  the raiders, :mod:`policies.hide_and_seek.scripted`) on the env the recipe trains on, with the state
  appended to each observation as in training (:func:`policies.hide_and_seek.selfplay.StateObservations`),
  and keeps every agent's ``(observation, action, discounted return)`` of every step;
- :func:`clone` fits a recipe model's actor to those actions (the log-likelihood of the
  demonstrated action, SB3's ``evaluate_actions``) and its critic to the returns (so that
  PPO's first advantages are not a random critic's), in seeded minibatches;
- :func:`action_agreement` is how often the model's most likely action is the demonstrated one
  (per action component), the fit's own check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from marl.progress import tqdm

from marl.validation import check_integer_at_least, check_number


@dataclass
class Demonstrations:
    """Every agent-step of the scripted episodes: observations ``(N, obs)`` (own observation then
    state), actions ``(N, components)``, discounted returns ``(N,)``, and per episode the fort
    and hidden fraction the scripted players reached (the teacher's level)."""

    observations: np.ndarray
    actions: np.ndarray
    returns: np.ndarray
    forts: np.ndarray
    hidden_fractions: np.ndarray

    def __len__(self) -> int:
        return len(self.actions)


def collect_demonstrations(env_fn, episodes: int, seed: int, gamma: float, hiders=None, seekers=None, learner=None,
                           progress: bool = True) -> Demonstrations:  # fmt: skip
    """``episodes`` episodes of ``hiders`` against ``seekers`` (classes of :mod:`policies.hide_and_seek.scripted`;
    default the fort builders against the raiders) on ``env_fn()``, seeds ``seed, seed + 1, ...``.

    ``learner`` (a policy, e.g. the model being cloned): it plays the hiders, stochastically, while
    the scripted hiders still say what they would do at every step (their action is the label kept):
    DAgger's rounds, which teach the learner to recover from the states its own mistakes lead to.

    The scripted seekers' label in preparation is the idle action (frozen, they make no plan: the
    env drops a frozen seeker's action). ``benchmarks/results/imitation.json`` was made before that,
    when those labels were the raiders' planned moves; the episodes played are the same."""
    from policies.hide_and_seek.scripted import FortBuildingHiders, RaidingSeekers
    from policies.hide_and_seek.selfplay import StateObservations

    check_integer_at_least("episodes", episodes, 1)
    check_number("gamma", gamma, 0.0, 1.0)
    env = StateObservations(env_fn())
    teams = [(hiders or FortBuildingHiders)(env.unwrapped, seed=seed), (seekers or RaidingSeekers)(env.unwrapped, seed=seed)]
    observations, actions, returns, forts, hidden = [], [], [], [], []
    for episode in tqdm(range(episodes), desc="demonstrations", unit="episode", disable=not progress, mininterval=10):
        obs, infos = env.reset(seed=seed + episode)
        trace = {agent: ([], [], []) for agent in env.possible_agents}
        while env.agents:
            act = {}
            for team in teams:
                act.update(team.act(obs))
            for agent, (o, a, _) in trace.items():
                if agent in obs:
                    o.append(obs[agent])
                    a.append(np.asarray(act[agent], dtype=np.int64))
            if learner is not None:
                act.update(learner.act({agent: obs[agent] for agent in obs if agent.startswith("hider")}, deterministic=False))
            obs, rewards, _, _, infos = env.step(act)
            for agent, (_, _, r) in trace.items():
                if agent in rewards:
                    r.append(float(rewards[agent]))
        for o, a, r in trace.values():
            observations.extend(o)
            actions.extend(a)
            returns.extend(_discounted(r, gamma))
        final = infos[env.possible_agents[0]]
        forts.append(float(final["fort"]))
        hidden.append(float(final["hidden_fraction"]))
    env.close()
    return Demonstrations(np.asarray(observations, dtype=np.float32), np.asarray(actions, dtype=np.int64),
                          np.asarray(returns, dtype=np.float32), np.asarray(forts), np.asarray(hidden))  # fmt: skip


def _discounted(rewards: list[float], gamma: float) -> list[float]:
    out, running = [0.0] * len(rewards), 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        out[t] = running
    return out


def clone(model, demos: Demonstrations, epochs: int = 10, batch_size: int = 1024, learning_rate: float = 1e-3,
          value_coef: float = 0.5, seed: int = 0, progress: bool = True) -> list[dict]:  # fmt: skip
    """Fit ``model.policy`` (an SB3 actor-critic) to ``demos``: minimise the demonstrated actions'
    negative log-likelihood plus ``value_coef`` times the critic's squared error on the returns.
    Returns one record per epoch (mean ``nll``, ``value_loss``)."""
    import torch

    check_integer_at_least("epochs", epochs, 1)
    check_integer_at_least("batch_size", batch_size, 1)
    check_number("learning_rate", learning_rate, 1e-12, 10.0)
    policy = policy_of(model)
    optimizer = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    obs, actions, returns = (torch.as_tensor(x) for x in (demos.observations, demos.actions, demos.returns))
    rng = np.random.default_rng(seed)
    history = []
    policy.set_training_mode(True)
    for _ in tqdm(range(epochs), desc="behaviour cloning", unit="epoch", disable=not progress):
        nll_sum, value_sum, batches = 0.0, 0.0, 0
        for chunk in np.array_split(rng.permutation(len(demos)), max(1, len(demos) // batch_size)):
            index = torch.as_tensor(chunk)
            values, log_prob, _ = policy.evaluate_actions(obs[index], actions[index])
            nll = -log_prob.mean()
            value_loss = torch.nn.functional.mse_loss(values.flatten(), returns[index])
            optimizer.zero_grad()
            (nll + value_coef * value_loss).backward()
            optimizer.step()
            nll_sum, value_sum, batches = nll_sum + nll.item(), value_sum + value_loss.item(), batches + 1
        history.append({"nll": nll_sum / batches, "value_loss": value_sum / batches})
    policy.set_training_mode(False)
    return history


def action_agreement(model, demos: Demonstrations, batch_size: int = 8192) -> np.ndarray:
    """Per action component, the share of ``demos``' steps whose demonstrated value is the model's most likely one."""
    import torch

    policy = policy_of(model)
    hits = np.zeros(demos.actions.shape[1])
    with torch.no_grad():
        for start in range(0, len(demos), batch_size):
            obs = torch.as_tensor(demos.observations[start : start + batch_size])
            predicted = policy.get_distribution(obs).mode().numpy()
            hits += (predicted == demos.actions[start : start + batch_size]).sum(axis=0)
    return hits / max(1, len(demos))


def policy_of(model):
    """The SB3 policy of ``model`` (an SB3 algorithm or a policy itself)."""
    return getattr(model, "policy", model)
