"""``marl train`` / ``marl eval`` end to end, checkpoints, resume, and their errors; a training
budget rounded up to whole pieces (and said so); ``--agent-id`` from the flag to the policy's input.
By subprocess, as a user runs it, except where a test reads the trained policy in-process."""

import json
import re
import signal
import subprocess
import sys
import time

from envs import warehouse_v0
from marl.app.cli import main
from policies.ppo import SharedPPO

TINY = ["--layout", "tiny", "--robots", "1", "--max-cycles", "100", "--no-progress"]
QUICK = ["--eval-episodes", "1", "--gif-steps", "2"]


def marl(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "marl.app.cli", *args], capture_output=True, text=True, timeout=timeout)


def marl_in_process(*args, capsys):
    """Run ``marl ARGS`` in this process: (exit status, stdout, stderr)."""
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def test_train_iql_then_eval(tmp_path):
    out = tmp_path / "run"
    result = marl("train", "warehouse", "--algo", "iql", "--steps", "3000", "--out", str(out), "--eval-episodes", "2", "--gif-steps", "20", *TINY)
    assert result.returncode == 0, result.stderr
    for name in ("run.json", "policy.zip", "metrics.json", "learning_curve.png", "evaluation.md", "episode.gif", "checkpoint/policy.zip"):
        assert (out / name).is_file(), name
    assert any((out / "tb").rglob("events.out.tfevents*"))
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["agent_steps"] == 3000
    rows = metrics["evaluation"]["rows"]
    assert set(rows) == {"trained (iql)", "random", "value iteration (each robot alone)", "fleet planner (cooperative A*)"}
    assert (out / "traffic.png").is_file()
    # One robot on tiny: the planner is the exact optimum, so it matches the upper reference closely.
    assert rows["value iteration (each robot alone)"]["deliveries_per_episode"] > rows["random"]["deliveries_per_episode"]
    assert metrics["evaluation"]["upper_reference"]["deliveries_per_episode"] > 0
    assert "upper reference" in result.stdout

    result = marl("eval", str(out), "--episodes", "2")
    assert result.returncode == 0, result.stderr
    assert "| trained (iql) |" in result.stdout and "| random |" in result.stdout
    result = marl("eval", str(out), "--episodes", "2", "--json")
    assert json.loads(result.stdout)["rows"]["trained (iql)"]["episodes"] == 2


def test_train_ppo_tiny_budget(tmp_path):
    out = tmp_path / "ppo"
    result = marl("train", "warehouse", "--algo", "ppo", "--steps", "1500", "--out", str(out), "--eval-episodes", "1", "--gif-steps", "5", *TINY)
    assert result.returncode == 0, result.stderr
    assert json.loads((out / "metrics.json").read_text())["agent_steps"] >= 1500
    assert marl("eval", str(out), "--episodes", "1").returncode == 0


def test_existing_run_needs_resume_and_missing_checkpoint_is_explained(tmp_path):
    out = tmp_path / "run"
    assert marl("train", "warehouse", "--algo", "iql", "--steps", "500", "--out", str(out), "--eval-episodes", "1", "--gif-steps", "2", *TINY).returncode == 0
    result = marl("train", "warehouse", "--algo", "iql", "--steps", "500", "--out", str(out), *TINY)
    assert result.returncode == 2 and "already holds a run; pass --resume" in result.stderr
    (out / "checkpoint" / "policy.zip").unlink()
    result = marl("train", "warehouse", "--algo", "iql", "--steps", "900", "--out", str(out), "--resume", *TINY)
    assert result.returncode == 2 and "--resume: no checkpoint in" in result.stderr
    assert "Traceback" not in result.stderr


def test_corrupted_checkpoint_gives_a_clear_error(tmp_path):
    out = tmp_path / "run"
    assert marl("train", "warehouse", "--algo", "iql", "--steps", "500", "--out", str(out), "--eval-episodes", "1", "--gif-steps", "2", *TINY).returncode == 0
    (out / "checkpoint" / "policy.zip").write_bytes(b"\x00garbage")
    result = marl("train", "warehouse", "--algo", "iql", "--steps", "900", "--out", str(out), "--resume", *TINY)
    assert result.returncode == 2
    assert "is not a readable IndependentQ file" in result.stderr and "Traceback" not in result.stderr
    result = marl("eval", str(tmp_path / "nowhere"))
    assert result.returncode == 2 and "run: no run folder at" in result.stderr


def test_interrupted_run_resumes_from_its_checkpoint(tmp_path):
    out = tmp_path / "run"
    # 16 arenas of 50-step episodes: a round of episodes ends every 800 agent-steps, so the
    # first checkpoint (2,000) comes after two rounds of curve records.
    short = [*TINY[:-2], "50", "--no-progress"]
    args = [sys.executable, "-m", "marl.app.cli", "train", "warehouse", "--algo", "iql", "--steps", "400000",
            "--checkpoint-every", "2000", "--out", str(out), *short]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    progress = out / "checkpoint" / "progress.json"
    deadline = time.monotonic() + 120
    try:
        while not progress.exists():
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no checkpoint within 120 s"
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    checkpointed = json.loads(progress.read_text())["agent_steps"]
    assert 2000 <= checkpointed < 400000
    assert not (out / "metrics.json").exists()  # it really died mid-run

    result = marl("train", "warehouse", "--algo", "iql", "--steps", str(checkpointed + 2000), "--out", str(out),
                  "--resume", "--eval-episodes", "1", "--gif-steps", "2", *short)
    assert result.returncode == 0, result.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["resumed_from_agent_steps"] == checkpointed
    assert metrics["agent_steps"] == checkpointed + 2000
    # The curve carries on from the checkpoint's records.
    assert metrics["curve"][0]["agent_steps"] <= checkpointed < metrics["curve"][-1]["agent_steps"]


def test_render_with_a_trained_policy(tmp_path):
    out = tmp_path / "run"
    assert marl("train", "warehouse", "--algo", "iql", "--steps", "500", "--out", str(out), "--eval-episodes", "1", "--gif-steps", "2", *TINY).returncode == 0
    frames = tmp_path / "frames"
    result = marl("render", "warehouse", "--policy", str(out), "--steps", "4", "--out", str(frames), "--no-mp4")
    assert result.returncode == 0, result.stderr
    assert len(list(frames.glob("frame_*.png"))) == 5
    result = marl("render", "hide_and_seek", "--policy", str(out), "--steps", "4", "--out", str(frames))
    assert result.returncode == 2 and "was trained on 'warehouse'" in result.stderr


def test_resume_without_steps_keeps_the_runs_own_budget(tmp_path):
    out = tmp_path / "run"
    args = ["train", "warehouse", "--algo", "iql", "--out", str(out), "--eval-episodes", "1", "--gif-steps", "2", *TINY]
    assert marl(*args, "--steps", "600").returncode == 0
    result = marl(*args, "--resume")
    assert result.returncode == 0, result.stderr
    assert "resuming" in result.stdout or "resuming" in result.stderr
    assert json.loads((out / "metrics.json").read_text())["agent_steps"] == 600
    assert json.loads((out / "run.json").read_text())["spec"]["steps"] == 600


def test_bad_seed_is_named_and_leaves_no_stuck_folder(tmp_path):
    out = tmp_path / "run"
    result = marl("train", "warehouse", "--algo", "iql", "--steps", "300", "--seed", "-1", "--out", str(out), *TINY)
    assert result.returncode == 2 and "--seed: must be an integer >= 0, got -1" in result.stderr
    # A start that failed before its first checkpoint does not block a fresh start.
    (out).mkdir()
    (out / "run.json").write_text('{"spec": {}}')
    result = marl("train", "warehouse", "--algo", "iql", "--steps", "300", "--out", str(out), "--eval-episodes", "1", "--gif-steps", "2", *TINY)
    assert result.returncode == 0, result.stderr


def test_damaged_run_json_gives_a_clear_error(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text('{"spec": {"env": "warehouse"}}')
    result = marl("eval", str(out))
    assert result.returncode == 2 and "does not hold a valid run spec" in result.stderr


def test_train_and_eval_hide_and_seek(tmp_path):
    out = tmp_path / "hs"
    result = marl("train", "hide_and_seek", "--algo", "ppo", "--steps", "1200", "--out", str(out), "--max-cycles", "40",
                  "--eval-episodes", "1", "--gif-steps", "3", "--no-progress")
    assert result.returncode == 0, result.stderr
    rows = json.loads((out / "metrics.json").read_text())["evaluation"]["rows"]
    assert set(rows) == {
        "trained vs trained", "trained vs random", "random vs trained", "random vs random",
        "trained vs chasing", "trained vs raiding", "trained vs raiding-around-boxes", "hiding vs trained", "fort-building vs trained",
    }  # fmt: skip
    # The recorded figures are those of the seeded evaluation episodes, replayed here in-process.
    from marl.app.training import evaluate_run, load_run

    spec, policy = load_run(out)
    replay = evaluate_run(spec, policy, 1, progress=False)["rows"]
    assert {name: row["hidden_fraction"] for name, row in rows.items()} == {name: row["hidden_fraction"] for name, row in replay.items()}
    assert all(0.0 <= r["hidden_fraction"] <= 1.0 for r in rows.values())
    result = marl("eval", str(out), "--episodes", "1")
    assert result.returncode == 0 and "| random vs random |" in result.stdout
    result = marl("eval", str(out), "--episodes", "3", "--seed", "5", "--json")
    assert result.returncode == 0, result.stderr
    matchups = json.loads(result.stdout)["matchups"]
    assert [(m["hiders"], m["seekers"]) for m in matchups][:4] == [("trained", "trained"), ("trained", "random"), ("random", "trained"), ("random", "random")]
    assert len(matchups) == len(rows) and all(m["episodes"] == 3 and m["hidden_fraction_se"] >= 0 and 0 <= m["fort_rate"] <= 1 for m in matchups)
    again = json.loads(marl("eval", str(out), "--episodes", "3", "--seed", "5", "--json").stdout)["matchups"]
    assert again == matchups  # stochastic play, seeded: the same figures
    from envs.hide_and_seek import report

    assert report.EVAL_EPISODES == 100 and report.EVAL_DETERMINISTIC is False


# --- budgets and --agent-id ---------------------------------------------------------------------


def test_iql_budget_rounds_up_to_whole_env_steps_and_says_so(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "warehouse", "--algo", "iql", "--steps", "1001", "--out", out, *QUICK,
            "--layout", "tiny", "--robots", "2", "--max-cycles", "100", "--no-progress"]
    status, _, err = marl_in_process(*args, capsys=capsys)
    assert status == 0, err
    assert "--steps 1,001: iql trains in pieces of 2 agent-steps (a PPO rollout, or one step of every agent), so this run trains 1,002 agent-steps" in err
    assert json.loads((out / "metrics.json").read_text())["agent_steps"] == 1002


def test_ppo_budget_is_whole_rollouts_said_before_training_and_the_bar_ends_at_it(tmp_path):
    out = tmp_path / "ppo"
    # 1 robot, 2 envs x 512 steps: rollouts of 1,024 agent-steps, so 1,500 becomes 2,048.
    result = subprocess.run([sys.executable, "-m", "marl.app.cli", "train", "warehouse", "--algo", "ppo", "--steps", "1500",
                             "--out", str(out), *QUICK, "--layout", "tiny", "--robots", "1", "--max-cycles", "100"],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    said = "--steps 1,500: ppo trains in pieces of 1,024 agent-steps (a PPO rollout, or one step of every agent), so this run trains 2,048 agent-steps"
    assert said in result.stderr
    bar = result.stderr[result.stderr.index(said):]
    assert bar.index(said) < bar.index("train ppo on warehouse")  # said before the bar starts
    shown = [(int(n), int(total)) for n, total in re.findall(r"train ppo on warehouse: +\d+% \| *(\d+)/(\d+) ", bar)]  # a log's lines (marl.progress)
    assert shown[-1] == (2048, 2048)
    assert all(total == 2048 and n <= 2048 for n, total in shown)
    assert json.loads((out / "metrics.json").read_text())["agent_steps"] == 2048


def test_train_with_agent_id_records_it_and_widens_the_policy_input(tmp_path, capsys):
    out = tmp_path / "run"
    status = main(["train", "warehouse", "--algo", "ppo", "--steps", "1000", "--out", str(out), "--layout", "tiny", "--robots", "2", "--max-cycles", "100", "--no-progress", *QUICK, "--agent-id"])
    assert status == 0, capsys.readouterr().err
    assert json.loads((out / "run.json").read_text())["spec"]["env_kwargs"]["agent_id"] is True
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=2)  # the same env without ids
    policy = SharedPPO.load(out / "policy.zip")
    assert policy.model.observation_space.shape == (env.obs_size + 2,)
    first_layer = next(iter(policy.model.policy.mlp_extractor.policy_net.parameters()))
    assert first_layer.shape[1] == env.obs_size + 2
