"""One network per team inside one PPO model: the hidden layers split by the team flag.

With one shared network, the team whose reward is denser (the seekers: chasing pays from
the first steps) shapes the hidden layers both teams use, and the hiders' rarer signal
(a fort pays only once it is built) is drowned. :class:`TeamSplitMlp` gives each team
its own actor and critic hidden layers. Its latent vector is

    [flag * hider_layers(x),  (1 - flag) * seeker_layers(x)]

with ``flag`` the observation's team feature (1 for a hider, 0 for a seeker), so a
sample's gradient reaches only its own team's layers; the output layers that SB3 puts on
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

        def _split(self, features, outputs):
            flag = features[:, self.team_feature : self.team_feature + 1]
            return torch.cat([flag * outputs[0], (1.0 - flag) * outputs[1]], dim=1)

        def forward(self, features):
            return self.forward_actor(features), self.forward_critic(features)

        def forward_actor(self, features):
            return self._split(features, [team.forward_actor(features) for team in self.teams])

        def forward_critic(self, features):
            return self._split(features, [team.forward_critic(features) for team in self.teams])

    return TeamSplitMlp
