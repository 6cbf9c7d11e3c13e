"""The lean policy computes what SB3's distributions compute, from the same networks.

:class:`policies.lean_policy.LeanActorCriticPolicy` replaces ``torch.distributions`` objects by
one ``log_softmax`` per action dimension; with the same weights it must give SB3's log
probabilities, entropies and values, its most likely actions, and samples drawn from the same
probabilities.
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from gymnasium import spaces  # noqa: E402
from stable_baselines3.common.policies import ActorCriticPolicy  # noqa: E402

from policies.lean_policy import LeanActorCriticPolicy  # noqa: E402
from policies.ppo import PPOConfig  # noqa: E402

SPACES = {
    "discrete": spaces.Discrete(5),
    "multi-discrete": spaces.MultiDiscrete([3, 2, 4]),
}


def pair(action_space, activation=torch.nn.Tanh):
    observation_space = spaces.Box(-1.0, 1.0, (7,), dtype=np.float32)
    kwargs = dict(lr_schedule=lambda _: 1e-3, net_arch=[16, 16], activation_fn=activation)
    torch.manual_seed(0)
    sb3 = ActorCriticPolicy(observation_space, action_space, **kwargs)
    lean = LeanActorCriticPolicy(observation_space, action_space, **kwargs)
    lean.load_state_dict(sb3.state_dict())
    return sb3, lean


@pytest.mark.parametrize("name", SPACES)
def test_log_probabilities_entropies_and_values_are_sb3s(name):
    sb3, lean = pair(SPACES[name])
    obs = torch.as_tensor(np.random.default_rng(0).uniform(-1, 1, (64, 7)), dtype=torch.float32)
    actions = torch.as_tensor(np.stack([SPACES[name].sample() for _ in range(64)]))
    expected = sb3.evaluate_actions(obs, actions)
    got = lean.evaluate_actions(obs, actions)
    for e, g in zip(expected, got):
        torch.testing.assert_close(g.reshape(e.shape), e, rtol=1e-5, atol=1e-6)
    # The gradients flow as SB3's do.
    got[1].sum().backward()
    assert all(p.grad is not None for p in lean.action_net.parameters())


@pytest.mark.parametrize("name", SPACES)
def test_deterministic_actions_are_sb3s_most_likely_ones(name):
    sb3, lean = pair(SPACES[name])
    obs = torch.as_tensor(np.random.default_rng(1).uniform(-1, 1, (200, 7)), dtype=torch.float32)
    with torch.no_grad():
        expected, expected_values, expected_log_prob = sb3(obs, deterministic=True)
        got, values, log_prob = lean(obs, deterministic=True)
    torch.testing.assert_close(got, expected)
    torch.testing.assert_close(values, expected_values)
    torch.testing.assert_close(log_prob, expected_log_prob, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(lean.predict(obs.numpy(), deterministic=True)[0], sb3.predict(obs.numpy(), deterministic=True)[0])


def test_samples_follow_the_policys_probabilities():
    _, lean = pair(spaces.Discrete(5))
    obs = torch.zeros((20_000, 7))  # one state, many draws
    torch.manual_seed(3)
    with torch.no_grad():
        actions, _, log_prob = lean(obs)
        probabilities = torch.softmax(lean.action_net(lean.mlp_extractor.forward_actor(obs[:1])), dim=-1)[0].numpy()
    frequencies = np.bincount(actions.numpy(), minlength=5) / len(actions)
    np.testing.assert_allclose(frequencies, probabilities, atol=0.015)  # 20k draws: ~3.5 standard errors
    np.testing.assert_allclose(log_prob.exp().numpy(), probabilities[actions.numpy()], rtol=1e-5)


def test_other_action_spaces_go_through_sb3s_distributions():
    box = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
    sb3, lean = pair(box)
    obs = torch.zeros((4, 7))
    actions = torch.zeros((4, 2))
    for e, g in zip(sb3.evaluate_actions(obs, actions), lean.evaluate_actions(obs, actions)):
        torch.testing.assert_close(g, e)


def test_the_activation_is_named_and_checked():
    assert PPOConfig().activation in ("tanh", "relu")
    with pytest.raises(ValueError, match=r"activation: must be one of \['relu', 'tanh'\], got 'sigmoid'"):
        PPOConfig(activation="sigmoid")
