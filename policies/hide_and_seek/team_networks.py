"""One network per team inside one PPO model: the hidden layers split by the team flag.

With one shared network, the team whose reward is denser (the seekers: chasing pays from
the first steps) shapes the hidden layers both teams use, and the hiders' rarer signal
(a fort pays only once it is built) is drowned. :class:`TeamSplitMlp` gives each team
its own actor and critic hidden layers. Its latent vector is

    [flag * hider_layers(x),  (1 - flag) * seeker_layers(x)]

with ``flag`` the observation's team feature (1 for a hider, 0 for a seeker), so a
sample's gradient reaches only its own team's layers (each team's layers run only on its own
rows, the other half of the latent vector left at zero: the same numbers as running both and
masking, at half the cost); the output layers that SB3 puts on
top (action logits, value) read that concatenation, so their weights split the same
way and only their biases are shared. It is a drop-in for SB3's ``MlpExtractor``:
:class:`policies.hide_and_seek.selfplay.StateCriticPolicy` uses it when given ``team_feature``
(the recipe's ``SelfPlayConfig(team_networks=True)``). One SB3 model, one ``policy.zip``:
``marl eval`` and the run folder work as for the shared network, while each team learns
with its own parameters (the Adam optimizer is one, its moments per parameter).
"""

from __future__ import annotations


def team_split_mlp_class():
    """The class, built on first use (torch and SB3 are imported only then)."""
    import torch
    from stable_baselines3.common.torch_layers import MlpExtractor
    from torch import nn

    class TeamSplitMlp(nn.Module):
        """Two of SB3's ``MlpExtractor`` (hiders, seekers), masked by the team flag (module docstring)."""

        def __init__(self, feature_dim: int, net_arch, activation_fn, device, team_feature: int):
            super().__init__()
            self.team_feature = int(team_feature)
            self.teams = nn.ModuleList(
                [MlpExtractor(feature_dim, net_arch=net_arch, activation_fn=activation_fn, device=device) for _ in range(2)]
            )
            self.latent_dim_pi = 2 * self.teams[0].latent_dim_pi
            self.latent_dim_vf = 2 * self.teams[0].latent_dim_vf

        def rows(self, features):
            """Where each team's rows are: ``(team, None, its weights)`` for a batch of one team
            alone (an opponent's or an evaluation's: its layers read the batch as it is, nothing
            gathered), else ``(None, each team's row indices, each team's weights)``; the weights
            are the flag and 1 - flag."""
            flag = features[:, self.team_feature : self.team_feature + 1]
            hider = flag[:, 0] > 0.5
            hiders = int(hider.sum())
            if hiders in (0, len(features)):
                team = 0 if hiders else 1
                return team, None, flag if hiders else 1.0 - flag
            return None, (hider.nonzero(as_tuple=True)[0], (~hider).nonzero(as_tuple=True)[0]), (flag, 1.0 - flag)

        def _split(self, features, forward, rows=None):
            """[flag * forward(hiders' layers), (1 - flag) * forward(seekers' layers)], each team's
            layers run on its own rows only (the masked half is 0 either way); ``rows``: what
            :meth:`rows` gave for these features' flags (read again if None)."""
            team, index, weights = self.rows(features) if rows is None else rows
            if index is None:  # one team's batch: its half is its layers on every row
                parts = {team: forward(self.teams[team], features) * weights}
            else:
                parts = {t: forward(self.teams[t], features[r]) * w[r] for t, (r, w) in enumerate(zip(index, weights))}
            width = next(iter(parts.values())).shape[1]
            latent = features.new_zeros((len(features), 2 * width))
            for t, part in parts.items():
                latent[slice(None) if index is None else index[t], t * width : (t + 1) * width] = part
            return latent

        def forward(self, features):
            return self.forward_both(features, features)

        def forward_actor(self, features):
            return self._split(features, _actor)

        def forward_critic(self, features):
            return self._split(features, _critic)

        def forward_both(self, pi_features, vf_features):
            """The actor's latent of ``pi_features`` and the critic's of ``vf_features``, whose team
            flags are the same (the actor's inputs are the critic's first ones): rows read once."""
            rows = self.rows(pi_features)
            return self._split(pi_features, _actor, rows), self._split(vf_features, _critic, rows)

    def _actor(team, x):
        return team.forward_actor(x)

    def _critic(team, x):
        return team.forward_critic(x)

    return TeamSplitMlp
