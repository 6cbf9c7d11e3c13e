"""PPOConfig's ranges, field by field, at and just past each end; its net_arch and activation checks; and
from_dict, which reads a run's algo_config back (JSON gives net_arch as a list)."""

import pytest

from policies.ppo import PPOConfig

RANGES = [("learning_rate", 1e-12, 10.0), ("gamma", 0.0, 1.0), ("gae_lambda", 0.0, 1.0), ("clip_range", 1e-6, 10.0),
          ("ent_coef", 0.0, 10.0), ("vf_coef", 0.0, 100.0)]


def test_the_defaults_are_valid_and_as_documented():
    c = PPOConfig()
    assert (c.n_envs, c.n_steps, c.batch_size, c.n_epochs) == (32, 32, 2048, 5)
    assert (c.learning_rate, c.gamma, c.gae_lambda, c.clip_range, c.ent_coef, c.vf_coef) == (1e-3, 0.99, 0.95, 0.2, 0.01, 0.5)
    assert c.net_arch == (48, 48) and c.activation == "relu"


@pytest.mark.parametrize("name", ["n_envs", "n_steps", "batch_size", "n_epochs"])
def test_counts_are_integers_of_at_least_one(name):
    assert getattr(PPOConfig(**{name: 1}), name) == 1
    for bad in (0, 2.0, True):
        with pytest.raises(ValueError) as error:
            PPOConfig(**{name: bad})
        assert str(error.value) == f"{name}: must be an integer >= 1, got {bad!r}"


@pytest.mark.parametrize("name, low, high", RANGES)
def test_rates_lie_in_their_ranges_ends_included(name, low, high):
    assert getattr(PPOConfig(**{name: low}), name) == low and getattr(PPOConfig(**{name: high}), name) == high
    for bad in (low - max(abs(low), 1e-6) * 0.5 if low else -1e-9, high * 1.01):
        with pytest.raises(ValueError) as error:
            PPOConfig(**{name: bad})
        assert str(error.value) == f"{name}: must lie in [{low}, {high}], got {bad!r}"
    with pytest.raises(ValueError, match=rf"^{name}: must be a number in "):
        PPOConfig(**{name: "0.1"})


@pytest.mark.parametrize("net_arch", [(), (0,), (32, -1), (32.0,), (True,)])
def test_net_arch_needs_positive_integer_layer_sizes(net_arch):
    with pytest.raises(ValueError) as error:
        PPOConfig(net_arch=net_arch)
    assert str(error.value) == f"net_arch: must be one or more positive layer sizes, got {net_arch!r}"
    assert PPOConfig(net_arch=(1,)).net_arch == (1,)


def test_activation_is_tanh_or_relu():
    assert PPOConfig(activation="tanh").activation == "tanh"
    with pytest.raises(ValueError) as error:
        PPOConfig(activation="gelu")
    assert str(error.value) == "activation: must be one of ['relu', 'tanh'], got 'gelu'"


def test_from_dict_reads_a_run_config_back_with_net_arch_a_tuple():
    fields = {"n_envs": 2, "net_arch": [16, 8], "activation": "tanh"}
    config = PPOConfig.from_dict(fields)
    assert config == PPOConfig(n_envs=2, net_arch=(16, 8), activation="tanh") and isinstance(config.net_arch, tuple)
    assert fields["net_arch"] == [16, 8]  # the caller's dict is left as it was
    assert PPOConfig.from_dict({"gamma": 0.5}) == PPOConfig(gamma=0.5)  # without net_arch: the default
