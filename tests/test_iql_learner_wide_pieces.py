"""IQLLearner on a vector env of more than 1,000 slots: no two whole vector steps fit in 2,000 agent-steps,
so each piece of a chunk (each bar update, each chance for a Ctrl-C) is one vector step."""

from __future__ import annotations

from marl.runs import RunDir
from policies.iql import IQLLearner
from policies.training import Curve, TrainSpec


class Bar:
    def __init__(self):
        self.updates, self.postfixes = [], []

    def update(self, n=1):
        self.updates.append(n)

    def set_postfix(self, *args, **kwargs):
        self.postfixes.append(args)


def test_a_vector_step_of_over_1000_slots_is_a_piece_of_its_own(tmp_path):
    """126 arenas of 8 robots: 1,008 slots; 2,500 agent-steps are two whole steps and the last one cut to 484."""
    spec = TrainSpec(env="warehouse", env_kwargs={"layout": "tiny", "n_robots": 8, "max_cycles": 50}, algo="iql", seed=4,
                     steps=2500, algo_config={"n_envs": 126})  # fmt: skip
    learner, bar = IQLLearner(spec, RunDir(tmp_path), None), Bar()
    assert learner.venv.num_envs == 1008
    learner.train_chunk(2500, Curve("warehouse"), bar)
    assert learner.agent_steps == 2500 and bar.updates == [1008, 1008, 484]
    learner.close()
