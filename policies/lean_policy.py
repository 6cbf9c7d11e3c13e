"""SB3's actor-critic policy with the categorical distribution worked out by hand.

SB3's ``ActorCriticPolicy`` builds a ``torch.distributions.Categorical`` (one per action
dimension for ``MultiDiscrete``) at every rollout step and every minibatch: the constructor
normalises the logits, validates its arguments and computes the probabilities, and
``log_prob`` broadcasts the actions against them; for a small network on a CPU these calls
cost about as much as the network itself (``docs/benchmarks.md``, training speed).
:class:`LeanActorCriticPolicy` computes the same quantities directly from one
``log_softmax`` per action dimension: actions drawn by ``torch.multinomial`` from the
probabilities (as ``Categorical.sample`` draws them) or the most likely one, their log
probability (a ``gather``) and the entropy. The networks, their initialisation, the optimiser
and everything else stay SB3's; a saved model loads into plain SB3 (``policy_class`` is
recorded, and the parameters are the same modules).

Anything but ``Discrete`` and ``MultiDiscrete`` actions goes through SB3's own code.
"""

from __future__ import annotations

import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy


class LeanActorCriticPolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` with hand-computed categorical sampling, log probabilities and entropy."""

    def __init__(self, observation_space, action_space, *args, **kwargs):
        super().__init__(observation_space, action_space, *args, **kwargs)
        if isinstance(action_space, spaces.Discrete):
            self._splits: list[int] | None = [int(action_space.n)]
        elif isinstance(action_space, spaces.MultiDiscrete) and action_space.nvec.ndim == 1:
            self._splits = [int(n) for n in action_space.nvec]
        else:
            self._splits = None  # SB3's distributions

    def _latents(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        features = self.extract_features(obs)
        if self.share_features_extractor:
            return self.mlp_extractor(features)
        pi_features, vf_features = features
        return self.mlp_extractor.forward_actor(pi_features), self.mlp_extractor.forward_critic(vf_features)

    def _log_probabilities(self, latent_pi: torch.Tensor) -> list[torch.Tensor]:
        """One (batch, n) tensor of log probabilities per action dimension."""
        logits = self.action_net(latent_pi)
        if len(self._splits) == 1:
            return [torch.log_softmax(logits, dim=-1)]
        return [torch.log_softmax(part, dim=-1) for part in torch.split(logits, self._splits, dim=-1)]

    def _act(self, latent_pi: torch.Tensor, deterministic: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """Actions (sampled, or the most likely) and their log probability, from the actor's latent."""
        chosen, log_prob = [], 0.0
        for log_p in self._log_probabilities(latent_pi):
            if deterministic:
                action = log_p.argmax(dim=-1)
            else:
                action = torch.multinomial(log_p.exp(), 1, replacement=True).squeeze(-1)
            chosen.append(action)
            log_prob = log_prob + log_p.gather(-1, action.unsqueeze(-1)).squeeze(-1)
        actions = chosen[0] if len(chosen) == 1 else torch.stack(chosen, dim=-1)
        return actions.reshape((-1, *self.action_space.shape)), log_prob

    def forward(self, obs: torch.Tensor, deterministic: bool = False):
        if self._splits is None:
            return super().forward(obs, deterministic)
        latent_pi, latent_vf = self._latents(obs)
        actions, log_prob = self._act(latent_pi, deterministic)
        return actions, self.value_net(latent_vf), log_prob

    def evaluate_actions(self, obs: torch.Tensor, actions: torch.Tensor):
        if self._splits is None:
            return super().evaluate_actions(obs, actions)
        latent_pi, latent_vf = self._latents(obs)
        values = self.value_net(latent_vf)
        taken = actions.long().reshape(len(actions), -1)
        log_prob, entropy = 0.0, 0.0
        for j, log_p in enumerate(self._log_probabilities(latent_pi)):
            log_prob = log_prob + log_p.gather(-1, taken[:, j : j + 1]).squeeze(-1)
            finite = log_p.clamp(min=torch.finfo(log_p.dtype).min)  # as Categorical.entropy: 0 * -inf counts 0
            entropy = entropy - (log_p.exp() * finite).sum(dim=-1)
        return values, log_prob, entropy

    def _predict(self, observation: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        if self._splits is None:
            return super()._predict(observation, deterministic)
        # The actor alone, as SB3's get_distribution reads it: no critic work to act.
        latent_pi = self.mlp_extractor.forward_actor(super(ActorCriticPolicy, self).extract_features(observation, self.pi_features_extractor))
        return self._act(latent_pi, deterministic)[0]
