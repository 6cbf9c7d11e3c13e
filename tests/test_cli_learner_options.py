"""``marl train`` exposes each learner's hyper-parameters as options (defaults read from its config)."""

import json
import re

import pytest

from marl.app import cli


def test_ppo_options_reach_the_run_and_the_network(tmp_path):
    out = tmp_path / "run"
    args = ["train", "warehouse", "--algo", "ppo", "--layout", "tiny", "--robots", "2", "--max-cycles", "20",
            "--steps", "256", "--n-envs", "2", "--n-steps", "32", "--batch-size", "64", "--epochs", "1",
            "--lr", "0.001", "--gamma", "0.95", "--ent-coef", "0.0", "--net-arch", "32,16",
            "--eval-episodes", "1", "--gif-steps", "2", "--no-progress", "--out", str(out)]  # fmt: skip
    assert cli.main(args) == 0
    config = json.loads((out / "run.json").read_text())["spec"]["algo_config"]
    assert config == {"n_envs": 2, "n_steps": 32, "batch_size": 64, "n_epochs": 1, "learning_rate": 0.001,
                      "gamma": 0.95, "ent_coef": 0.0, "net_arch": [32, 16]}  # fmt: skip
    from policies.ppo import SharedPPO

    model = SharedPPO.load(out / "policy.zip").model
    assert model.learning_rate == 0.001 and model.gamma == 0.95 and model.n_epochs == 1
    assert [layer.out_features for layer in model.policy.mlp_extractor.policy_net if hasattr(layer, "out_features")] == [32, 16]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--lr", "-1"], r"--lr: must lie in"),
        (["--net-arch", "abc"], r"--net-arch: must be comma-separated integers"),
        (["--batch-size", "0"], r"--batch-size: must be an integer >= 1"),
        (["--algo", "iql", "--n-steps", "8"], r"--n-steps: an option of --algo ppo, not of iql"),
        (["--algo", "iql", "--exploration", "greedy"], r"--exploration: must be one of"),
    ],
)
def test_bad_learner_options_name_the_flag(extra, message, tmp_path, capsys):
    assert cli.main(["train", "warehouse", "--out", str(tmp_path / "run"), *extra]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "run").exists()
