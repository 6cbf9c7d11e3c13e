"""Behaviour cloning from the scripted players: what the demonstrations hold, that the fit learns
them, and DAgger's labels when the learner drives."""

import numpy as np
import pytest

from envs import hide_and_seek_v1
from policies.hide_and_seek.imitation import _discounted, action_agreement, clone, collect_demonstrations
from policies.hide_and_seek.selfplay import SelfPlayConfig, StateObservations, selfplay_model

CONFIG = SelfPlayConfig(n_envs=2, n_steps=40, batch_size=80, n_epochs=1, net_arch=(32,), curriculum=(), curriculum_gate=None,
                        default_game_share=0.0)  # fmt: skip


def env_fn(**kwargs):
    return hide_and_seek_v1.parallel_env(max_cycles=40)


class StandStill:
    """Every hider does nothing (drive none, no turn, no grab, no lock)."""

    def act(self, observations, deterministic=True):
        return {a: np.array([1, 1, 1, 0, 0]) for a in observations}


def test_the_demonstrations_hold_every_agent_step_with_the_state_and_valid_actions():
    demos = collect_demonstrations(env_fn, 2, seed=7, gamma=0.98, progress=False)
    env = StateObservations(env_fn())
    agents = len(env.possible_agents)
    assert len(demos) == 2 * 40 * agents
    assert demos.observations.shape == (len(demos), env.observation_space("hider_0").shape[0])
    assert ((demos.actions >= 0) & (demos.actions < np.array([3, 3, 3, 2, 3]))).all()
    assert demos.forts.shape == demos.hidden_fractions.shape == (2,)
    # The hiders' labels are the builders': they move and grab, not the do-nothing action.
    hider = demos.observations[:, 0] == 1.0
    assert (demos.actions[hider, 3] == 1).any() and (demos.actions[hider, :2] != 1).any()


def test_discounted_returns():
    assert _discounted([1.0, 0.0, 2.0], 0.5) == [1.0 + 0.5 * 0.0 + 0.25 * 2.0, 1.0, 2.0]
    assert _discounted([], 0.9) == []


def test_cloning_lowers_the_loss_and_raises_the_agreement():
    demos = collect_demonstrations(env_fn, 2, seed=3, gamma=CONFIG.gamma, progress=False)
    model, _ = selfplay_model(env_fn, CONFIG, seed=0)
    before = action_agreement(model, demos)
    history = clone(model, demos, epochs=15, batch_size=64, learning_rate=3e-3, seed=0, progress=False)
    after = action_agreement(model, demos)
    assert history[-1]["nll"] < 0.7 * history[0]["nll"]
    assert history[-1]["value_loss"] < history[0]["value_loss"]
    assert after[:3].mean() > before[:3].mean() + 0.15


def test_a_driving_learner_is_labelled_by_the_scripted_hiders():
    """DAgger: the learner's actions are played (the hiders stand still, so no plank moves and no
    fort is built), the builders' actions are kept as labels."""
    demos = collect_demonstrations(env_fn, 1, seed=5, gamma=0.98, learner=StandStill(), progress=False)
    hider = demos.observations[:, 0] == 1.0
    layout = env_fn().observation_layout
    # Rows come agent by agent: hider_0's 40 steps first; in its 16 steps of preparation nobody else moves it.
    position = demos.observations[:16, layout.slice("position")]
    assert np.ptp(position, axis=0).max() < 0.01  # hider_0 stayed where it spawned
    assert (demos.actions[hider, :2] != 1).any()  # while the labels say where the builders would drive
    assert demos.forts.tolist() == [0.0]


@pytest.mark.parametrize("name, kwargs", [("episodes", {"episodes": 0}), ("gamma", {"gamma": 1.5})])
def test_bad_arguments_name_the_parameter(name, kwargs):
    arguments = {"env_fn": env_fn, "episodes": 1, "seed": 0, "gamma": 0.98, "progress": False, **kwargs}
    with pytest.raises(ValueError, match=name):
        collect_demonstrations(**arguments)
