"""PPOLearner, what ``marl train --algo ppo`` runs: a chunk trains the asked agent-steps on the spec's
batched vector env, moves the bar by the agent-steps stepped and adds one curve record per finished
episode (also to TensorBoard); a Ctrl-C checkpoints only the rollouts the weights have learned from,
and the checkpoint resumes reproducibly; an env without a batched vector env trains through SuperSuit.

Real SB3 training on the tiny warehouse: two arenas of two robots, rollouts of 8 env steps (32 agent-steps).
"""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator  # noqa: E402

from marl import interrupts  # noqa: E402
from marl.runs import RunDir  # noqa: E402
from policies.ppo import PPOLearner  # noqa: E402
from policies.sb3_vec_env import SB3VectorEnv  # noqa: E402
from policies.training import Curve, TrainSpec  # noqa: E402

ALGO_CONFIG = {"n_envs": 2, "n_steps": 8, "batch_size": 32, "n_epochs": 1, "net_arch": [8]}
ROLLOUT = 8 * 2 * 2  # n_steps x arenas x robots
STEP = 2 * 2  # one env step of every arena: the agent-steps of one bar update


def spec(env="warehouse", **overrides) -> TrainSpec:
    fields = dict(env=env, env_kwargs={"layout": "tiny", "n_robots": 2, "max_cycles": 8}, algo="ppo", seed=1,
                  steps=2 * ROLLOUT, train_overrides={"shaping": 0.05}, algo_config=ALGO_CONFIG)  # fmt: skip
    return TrainSpec(**{**fields, **overrides})


def weights(learner) -> np.ndarray:
    return np.concatenate([p.detach().numpy().ravel() for p in learner.policy.model.policy.parameters()])


class Bar:
    """A progress bar keeping what it is told; ``press_at``: its n-th update presses Ctrl-C (a real SIGINT)."""

    def __init__(self, press_at: int | None = None):
        self.updates, self.postfixes, self.press_at = [], [], press_at

    def update(self, n=1):
        self.updates.append(n)
        if len(self.updates) == self.press_at:
            os.kill(os.getpid(), signal.SIGINT)

    def set_postfix(self, *args, **kwargs):
        self.postfixes.append(args)


class KeptCurve(Curve):
    """The run's curve, keeping the final infos each record was made from."""

    def __init__(self, env_name: str, writer=None):
        super().__init__(env_name, writer=writer)
        self.final_infos = []

    def add(self, agent_steps, episode_return, final_infos):
        self.final_infos.append(final_infos)
        super().add(agent_steps, episode_return, final_infos)


@pytest.fixture
def sigint_default():
    """Ctrl-C raising as in a terminal, also where this runs in the background (which ignores SIGINT)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def episode_scalars(run: RunDir) -> dict[str, list[tuple[int, float]]]:
    """The ``episode/*`` scalars of the run's TensorBoard folder: tag -> [(step, value)]."""
    (folder,) = run.tensorboard.iterdir()
    assert folder.name == "ppo_0"  # one TensorBoard run, continued by every chunk and every resume
    events = EventAccumulator(str(folder))
    events.Reload()
    return {tag: [(e.step, e.value) for e in events.Scalars(tag)] for tag in events.Tags()["scalars"] if tag.startswith("episode/")}


def test_a_chunk_trains_the_asked_steps_moves_the_bar_and_curves_every_episode(tmp_path):
    run = RunDir(tmp_path)
    assert PPOLearner.steps_granularity(spec()) == ROLLOUT
    learner = PPOLearner(spec(), run, None)
    assert type(learner.policy.model.get_env().venv) is SB3VectorEnv  # the batched vector env, in this process
    other_seed = PPOLearner(spec(seed=2), RunDir(tmp_path / "other"), None)
    assert not np.array_equal(weights(other_seed), weights(learner))  # seeded by the spec
    other_seed.close()
    # As marl train builds it: the curve gets the learner's writer (None: SB3 writes the episode/* scalars itself).
    before, curve, bar = weights(learner), KeptCurve("warehouse", writer=learner.writer), Bar()
    learner.train_chunk(2 * ROLLOUT, curve, bar)
    assert learner.agent_steps == 2 * ROLLOUT and not np.array_equal(weights(learner), before)
    assert bar.updates == [STEP] * 16  # every env step of both arenas
    # One record per finished episode (8 env steps each, both arenas at once), made from its own arena's two robots.
    assert [r["agent_steps"] for r in curve.records] == [ROLLOUT, ROLLOUT, 2 * ROLLOUT, 2 * ROLLOUT]
    for record, infos in zip(curve.records, curve.final_infos):
        assert sorted(infos) == [0, 1]
        arena_return = infos[0]["episode_return"]  # the env's own figure: the mean over the arena's robots
        assert infos[1]["episode_return"] == arena_return and infos[0]["kpis"] == infos[1]["kpis"]
        assert record["episode_return"] == pytest.approx(arena_return, abs=1e-5)
        assert record["deliveries"] == infos[0]["deliveries"] + infos[1]["deliveries"]
    assert len({r["episode_return"] for r in curve.records}) >= 3  # (the arenas and episodes differ)
    assert len(bar.postfixes) == 4 and bar.postfixes[-1] == (curve.postfix(),) and set(curve.postfix()) == {"return", "deliveries"}
    # TensorBoard: each rollout's mean of its episodes' figures, at the agent-steps it ended on.
    scalars = episode_scalars(run)
    assert set(scalars) == {"episode/episode_return", "episode/deliveries"}
    for key in ("episode_return", "deliveries"):
        expected = [(n, np.mean([r[key] for r in curve.records if r["agent_steps"] == n])) for n in (ROLLOUT, 2 * ROLLOUT)]
        assert [s for s, _ in scalars[f"episode/{key}"]] == [n for n, _ in expected]
        np.testing.assert_allclose([v for _, v in scalars[f"episode/{key}"]], [v for _, v in expected], atol=1e-5)
    learner.close()


def test_a_ctrl_c_checkpoints_the_trained_rollouts_and_the_checkpoint_resumes_reproducibly(tmp_path, sigint_default):
    reference = PPOLearner(spec(), RunDir(tmp_path / "reference"), None)
    reference.train_chunk(ROLLOUT, Curve("warehouse"), Bar())
    reference.close()
    run = RunDir(tmp_path / "run")
    learner, curve = PPOLearner(spec(), run, None), Curve("warehouse")
    # Ctrl-C in the third env step of the second rollout: raised at the next bar update, as in marl train.
    with interrupts.catching_interrupts():
        with pytest.raises(KeyboardInterrupt):
            learner.train_chunk(2 * ROLLOUT, curve, interrupts.CheckedBar(Bar(press_at=8 + 3)))
        interrupts.clear()
    learner.on_interrupt()
    # Only the first rollout was learned from: the weights and the count of one chunk of one rollout.
    assert learner.agent_steps == ROLLOUT
    np.testing.assert_array_equal(weights(learner), weights(reference))
    checkpoint = learner.policy.save(run.checkpoint_policy)
    learner.close()

    resumed = []
    for _ in range(2):
        again = PPOLearner(spec(), run, checkpoint)
        assert again.agent_steps == ROLLOUT and type(again.policy.model.get_env().venv) is SB3VectorEnv
        np.testing.assert_array_equal(weights(again), weights(reference))
        again.on_interrupt()  # interrupted before it trained: the checkpoint's count stands
        assert again.agent_steps == ROLLOUT
        bar = Bar()
        again.train_chunk(ROLLOUT, Curve("warehouse"), bar)
        assert again.agent_steps == 2 * ROLLOUT and sum(bar.updates) == ROLLOUT
        resumed.append(weights(again))
        again.close()
    assert not np.array_equal(resumed[0], weights(reference))
    np.testing.assert_array_equal(resumed[0], resumed[1])  # the spec's seed reseeds the arenas: the same training
    # The resumed parts log into the run's own TensorBoard folder, going on from the agent-steps resumed at.
    assert sorted(s for s, _ in episode_scalars(run)["episode/episode_return"]) == [ROLLOUT, 2 * ROLLOUT, 2 * ROLLOUT]  # (across event files: their order is not fixed)


def test_a_ctrl_c_after_a_chunks_last_step_keeps_the_whole_chunk(tmp_path, sigint_default):
    """Pressed after the bar's last update (during the last rollout's update): the chunk finishes, and every
    agent-step of it has been learned from, so the checkpoint counts them all."""
    learner = PPOLearner(spec(), RunDir(tmp_path), None)
    with interrupts.catching_interrupts():
        learner.train_chunk(2 * ROLLOUT, Curve("warehouse"), interrupts.CheckedBar(Bar(press_at=16)))
        with pytest.raises(KeyboardInterrupt):
            interrupts.raise_if_interrupted()  # marl train's check between chunks
        interrupts.clear()
    learner.on_interrupt()
    assert learner.agent_steps == 2 * ROLLOUT
    learner.close()


def test_the_worker_count_reaches_the_worker_pool_fresh_or_resumed(tmp_path):
    """--workers: refused by the pool before it starts any process when it cannot split the arenas (3 for 2)."""
    run = RunDir(tmp_path)
    with pytest.raises(ValueError, match=r"^workers: must lie in \[1, 2\] \(at most one per arena\), got 3$"):
        PPOLearner(spec(), run, None, workers=3)
    learner = PPOLearner(spec(), run, None)
    checkpoint = learner.policy.save(run.checkpoint_policy)
    learner.close()
    with pytest.raises(ValueError, match=r"^workers: must lie in \[1, 2\] \(at most one per arena\), got 3$"):
        PPOLearner(spec(), run, checkpoint, workers=3)


def test_an_env_without_a_vector_env_trains_through_supersuit_with_its_training_overrides(tmp_path, without_vector_env):
    returns = {}
    for shaping in (0.0, 0.5):
        learner = PPOLearner(spec(without_vector_env, train_overrides={"shaping": shaping}), RunDir(tmp_path / str(shaping)), None)
        assert type(learner.policy.model.get_env().venv) is not SB3VectorEnv  # SuperSuit's copies
        curve = Curve(without_vector_env)
        learner.train_chunk(ROLLOUT, curve, Bar())
        assert learner.agent_steps == ROLLOUT and [r["agent_steps"] for r in curve.records] == [ROLLOUT, ROLLOUT]
        returns[shaping] = [r["episode_return"] for r in curve.records]
        learner.close()
    # The same seed and weights play the same first episodes: only the shaping the training env adds differs.
    assert returns[0.0] != returns[0.5]


def test_a_resumed_run_is_seeded_from_its_seed_and_the_steps_done(tmp_path):
    """SB3's load reseeds with the seed saved in the file; a resumed chunk must not replay the first
    chunk's episodes and sampling noise: it starts from seed + agent-steps done (as IQL's does)."""
    import torch

    def first_observations(learner) -> np.ndarray:
        return learner.policy.model.get_env().reset()

    run = RunDir(tmp_path / "run")
    fresh = PPOLearner(spec(), run, None)
    first_chunk = first_observations(fresh)
    fresh.train_chunk(ROLLOUT, Curve("warehouse"), Bar())
    checkpoint = fresh.policy.save(run.checkpoint_policy)
    fresh.close()

    resumed = PPOLearner(spec(), run, checkpoint)
    assert torch.initial_seed() == 1 + ROLLOUT
    resumed_start = first_observations(resumed)
    resumed.close()
    assert not np.array_equal(resumed_start, first_chunk)
    seeded_there = PPOLearner(spec(seed=1 + ROLLOUT), RunDir(tmp_path / "other"), None)
    np.testing.assert_array_equal(resumed_start, first_observations(seeded_there))
    seeded_there.close()
