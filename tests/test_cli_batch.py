"""``marl train`` / ``marl eval`` on the warehouse's batch task: makespans with standard errors, every row."""

import json
import subprocess
import sys

BATCH = ["--layout", "tiny", "--robots", "2", "--max-cycles", "150", "--task", "batch", "--parts", "6", "--no-progress"]


def marl(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "marl.app.cli", *args], capture_output=True, text=True, timeout=timeout)


def test_batch_run_evaluates_makespans_for_every_policy(tmp_path):
    out = tmp_path / "run"
    result = marl("train", "warehouse", "--algo", "iql", "--steps", "2000", "--out", str(out), "--eval-episodes", "2", "--gif-steps", "2", *BATCH)
    assert result.returncode == 0, result.stderr
    assert json.loads((out / "run.json").read_text())["spec"]["env_kwargs"]["n_parts"] == 6
    result = marl("eval", str(out), "--episodes", "3")
    assert result.returncode == 0, result.stderr
    table = result.stdout
    assert "| policy | makespan (steps) | batches finished |" in table
    for row in ("trained (iql)", "random", "value iteration (each robot alone)", "fleet planner (cooperative A*)",
                "reference (6 parts / robots x single-robot cycle)"):  # fmt: skip
        assert f"| {row} |" in table, row
    planner_row = next(line for line in table.splitlines() if line.startswith("| fleet planner"))
    assert " ± " in planner_row and "| 100% |" in planner_row  # three finished batches: a mean and its SE
    assert (out / "traffic.png").is_file() and "traffic map" in table
    figures = json.loads(marl("eval", str(out), "--episodes", "2", "--json").stdout)
    planner = figures["rows"]["fleet planner (cooperative A*)"]
    assert planner["batches_finished"] == 1.0 and planner["makespan"] <= 150
    assert figures["batch_reference"]["makespan"] > 0


def test_bad_task_options_are_refused(tmp_path):
    base = ["train", "warehouse", "--algo", "iql", "--steps", "100", "--out", str(tmp_path / "r"), "--layout", "tiny", "--robots", "1"]
    for extra, message in (
        (["--parts", "5"], "n_parts: only the batch task has a number of parts"),
        (["--task", "batch"], "n_parts: the batch task needs the number of parts"),
        (["--task", "batch", "--parts", "five"], "--parts: must be an integer, got 'five'"),
        (["--task", "batches", "--parts", "5"], "task: must be one of ['continuing', 'batch']"),
    ):
        result = marl(*base, *extra)
        assert result.returncode == 2 and message in result.stderr, (extra, result.stderr)
        assert "Traceback" not in result.stderr
