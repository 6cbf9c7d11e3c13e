"""``marl`` on run folders: one training at a time (the lock, and a lock a dead process left),
Ctrl-C saving a checkpoint and printing the command that resumes it, ``--out`` that is a file,
run.json edited by hand (or from before the trained spec was recorded) refused naming the
mismatch, resuming (a finished run does nothing; two resumes of one checkpoint agree), and
``marl eval`` on a folder of runs and by default. Signals and locks by subprocess; the rest
through ``main()`` in-process."""

import json
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest

from marl.app.cli import main

TINY = ["--layout", "tiny", "--robots", "1", "--max-cycles", "100", "--no-progress"]
QUICK = ["--eval-episodes", "1", "--gif-steps", "2"]


def marl(*args, capsys):
    """Run ``marl ARGS`` in this process: (exit status, stdout, stderr)."""
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def start(*args):
    # SIGINT back to its default in the child: a test run started in the background (CI, a job
    # runner) inherits SIGINT ignored, and Python then never raises KeyboardInterrupt.
    return subprocess.Popen([sys.executable, "-m", "marl.app.cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def wait_for(path, proc, seconds=120):
    deadline = time.monotonic() + seconds
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, f"no {path.name} within {seconds} s"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def iql_run(tmp_path_factory):
    """A finished 2-robot IQL run on tiny (run.json, checkpoint, policy, metrics)."""
    out = tmp_path_factory.mktemp("iql") / "run"
    assert main(["train", "warehouse", "--algo", "iql", "--steps", "1000", "--out", str(out), *QUICK,
                 "--layout", "tiny", "--robots", "2", "--max-cycles", "100", "--no-progress"]) == 0
    return out


def copy_run(src, dst):
    shutil.copytree(src, dst)
    return dst


def edit_run_json(folder, edit):
    data = json.loads((folder / "run.json").read_text())
    edit(data["spec"])
    (folder / "run.json").write_text(json.dumps(data))


# --- one training at a time, Ctrl-C, --out ---------------------------------------------------


def test_ctrl_c_saves_a_checkpoint_says_how_to_resume_and_exits_130(tmp_path, capsys):
    out = tmp_path / "run"
    proc = start("train", "warehouse", "--algo", "iql", "--steps", "5000000", "--checkpoint-every", "1000", "--out", out, *TINY)
    # Interrupt once training runs (numba's one-off kernel loading, earlier, swallows a SIGINT in a ctypes callback).
    wait_for(out / "checkpoint" / "progress.json", proc)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    progress = json.loads((out / "checkpoint" / "progress.json").read_text())
    steps = progress["agent_steps"]
    assert steps > 0 and (out / "checkpoint" / "policy.zip").is_file()
    assert stderr.strip().splitlines()[-1] == (
        f"marl train: interrupted at {steps:,} agent-steps; resume with `marl train warehouse --out {out} --resume`")
    assert not (out / ".lock").exists()
    # ... and the line's command resumes it.
    status, printed, err = marl("train", "warehouse", "--out", out, "--resume", "--steps", steps + 500, *QUICK, "--no-progress", capsys=capsys)
    assert status == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["resumed_from_agent_steps"] == steps and metrics["agent_steps"] == steps + 500
    # The times say which part they are: every part's (the checkpoint's time plus this part's), and this part's.
    assert progress["train_seconds"] > 0 and metrics["part_agent_steps"] == 500
    assert metrics["train_seconds"] == pytest.approx(progress["train_seconds"] + metrics["part_train_seconds"])
    assert metrics["agent_steps_per_second"] == pytest.approx(500 / metrics["part_train_seconds"])
    assert f"trained {steps + 500:,} agent-steps in {metrics['train_seconds']:.0f} s over all parts (this part: 500 agent-steps in " in printed


def test_a_second_training_into_the_same_folder_is_refused_while_the_first_runs(tmp_path, capsys):
    out = tmp_path / "run"
    first = start("train", "warehouse", "--algo", "iql", "--steps", "5000000", "--checkpoint-every", "1000", "--out", out, *TINY)
    try:
        wait_for(out / "checkpoint" / "progress.json", first)
        assert (out / ".lock").read_text().strip() == str(first.pid)
        status, _, err = marl("train", "warehouse", "--algo", "iql", "--seed", "7", "--steps", "500", "--out", out, *TINY, capsys=capsys)
        assert status == 2
        assert f"--out: {str(out)!r} is in use by another marl train (pid {first.pid}); wait for it to finish" in err
        assert json.loads((out / "run.json").read_text())["spec"]["seed"] == 0  # the first run's files only
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
    assert first.returncode == 130


def test_a_lock_file_left_by_a_dead_process_does_not_block(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / ".lock").write_text(f"{dead.pid}\n")  # what a killed run leaves behind
    status, _, err = marl("train", "warehouse", "--algo", "iql", "--steps", "300", "--out", out, *QUICK, *TINY, capsys=capsys)
    assert status == 0, err
    assert (out / "policy.zip").is_file() and not (out / ".lock").exists()


@pytest.mark.parametrize("command", ["train", "render"])
def test_out_that_is_a_file_or_lies_under_one(tmp_path, capsys, command):
    afile = tmp_path / "notes.txt"
    afile.write_text("mine")
    extra = ["--algo", "iql", "--steps", "300"] if command == "train" else ["--steps", "1"]
    status, _, err = marl(command, "warehouse", *extra, "--out", afile, capsys=capsys)
    assert status == 2 and f"--out: {str(afile)!r} is a file, not a folder" in err
    status, _, err = marl(command, "warehouse", *extra, "--out", afile / "run", capsys=capsys)
    assert status == 2 and f"--out: {str(afile / 'run')!r} lies under {str(afile)!r}, which is a file, not a folder" in err
    assert afile.read_text() == "mine"


# --- run.json edited by hand --------------------------------------------------------------------

EDITS = {
    "algo": (lambda s: s.update(algo="ppo"), r"algo is 'ppo' in run.json, 'iql' when trained"),
    "robots": (lambda s: s["env_kwargs"].update(n_robots=8), r"env_kwargs\['n_robots'\] is 8 in run.json, 2 when trained"),
    "layout": (lambda s: s["env_kwargs"].update(layout="garment"), r"env_kwargs\['layout'\] is 'garment' in run.json, 'tiny' when trained"),
}


@pytest.mark.parametrize("edit", sorted(EDITS))
def test_a_hand_edited_run_json_is_refused_naming_the_mismatch(iql_run, tmp_path, capsys, edit):
    change, message = EDITS[edit]
    folder = copy_run(iql_run, tmp_path / "run")
    edit_run_json(folder, change)
    for args in (["eval", folder, "--episodes", "1"],
                 ["render", "warehouse", "--policy", folder, "--steps", "1", "--out", tmp_path / "frames"],
                 ["train", "warehouse", "--out", folder, "--resume", "--steps", "2000", "--no-progress"]):
        status, _, err = marl(*args, capsys=capsys)
        assert status == 2, (args, err)
        assert re.search(rf"run: '.*run.json' no longer matches its policy \({message}\); restore run.json", err), err
        assert "Traceback" not in err
    assert json.loads((folder / "metrics.json").read_text())["agent_steps"] == 1000  # nothing was trained


def test_a_run_from_before_the_record_is_checked_against_the_policy_itself(iql_run, tmp_path, capsys):
    folder = copy_run(iql_run, tmp_path / "run")
    progress = json.loads((folder / "checkpoint" / "progress.json").read_text())
    del progress["trained_spec"]
    (folder / "checkpoint" / "progress.json").write_text(json.dumps(progress))
    edit_run_json(folder, lambda s: s["env_kwargs"].update(n_robots=3))
    status, _, err = marl("eval", folder, "--episodes", "1", capsys=capsys)
    assert status == 2
    assert "run: the saved policy does not fit warehouse" in err and "the policy has 2 agents ['robot_0', 'robot_1'], the env 3" in err
    edit_run_json(folder, lambda s: s["env_kwargs"].update(n_robots=2, layout="garment"))
    status, _, err = marl("eval", folder, "--episodes", "1", capsys=capsys)
    assert status == 2 and "the policy's state encoder does not fit the env (it differs in ['height', 'width']" in err


@pytest.mark.parametrize("damage", [b"{not json", b"\xff\xfe", b"[1, 2]"])
def test_eval_serves_a_finished_run_whose_checkpoint_progress_is_damaged_and_resume_refuses_it(iql_run, tmp_path, capsys, damage):
    folder = copy_run(iql_run, tmp_path / "run")
    (folder / "checkpoint" / "progress.json").write_bytes(damage)
    status, out, err = marl("eval", folder, "--episodes", "1", "--json", capsys=capsys)
    assert status == 0, err
    assert json.loads(out)
    assert re.search(r"warning: checkpoint: '.*progress.json' (is not valid JSON|is not UTF-8 text|does not hold a JSON object).*using the finished policy", err), err
    status, _, err = marl("train", "warehouse", "--out", folder, "--resume", "--steps", "2000", "--no-progress", capsys=capsys)
    assert status == 2 and re.search(r"checkpoint: '.*progress.json' (is not valid JSON|is not UTF-8 text|does not hold a JSON object)", err), err
    assert "Traceback" not in err
    assert json.loads((folder / "metrics.json").read_text())["agent_steps"] == 1000  # nothing was trained


# --- resuming ------------------------------------------------------------------------------------


def test_resume_of_a_finished_run_says_it_is_complete_and_does_nothing(iql_run, tmp_path, capsys):
    folder = copy_run(iql_run, tmp_path / "run")
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    status, out, err = marl("train", "warehouse", "--out", folder, "--resume", "--no-progress", capsys=capsys)
    assert status == 0, err
    assert out.strip() == f"{folder} is complete: it trained 1,000 agent-steps of its budget of 1,000; nothing to do (give --resume a larger --steps to train on)"
    assert "trained" not in err and "eval" not in err
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()} == before  # not a byte rewritten


def test_two_resumes_from_one_checkpoint_give_identical_metrics(tmp_path, capsys):
    base = tmp_path / "base"
    assert main(["train", "warehouse", "--algo", "iql", "--steps", "800", "--checkpoint-every", "400", "--out", str(base), *TINY, *QUICK]) == 0
    metrics = []
    for name in ("a", "b"):
        folder = shutil.copytree(base, tmp_path / name)
        assert main(["train", "warehouse", "--out", str(folder), "--resume", "--steps", "1600", "--no-progress"]) == 0
        data = json.loads((folder / "metrics.json").read_text())
        metrics.append({k: v for k, v in data.items() if k not in ("train_seconds", "train_cpu_seconds", "agent_steps_per_second", "part_train_seconds", "part_train_cpu_seconds")})
    capsys.readouterr()
    assert metrics[0]["agent_steps"] == 1600 and metrics[0]["resumed_from_agent_steps"] == 800
    assert metrics[0] == metrics[1]
    assert (tmp_path / "a" / "policy.zip").read_bytes() != b""


# --- marl eval -----------------------------------------------------------------------------------


def test_eval_of_a_folder_of_runs_says_it_is_not_a_run_folder(iql_run, capsys):
    status, _, err = marl("eval", iql_run.parent, capsys=capsys)
    assert status == 2
    assert err.strip() == (f"marl eval: error: run: {str(iql_run.parent)!r} is not a run folder (it holds no run.json); "
                           f"the run folders in it are [{str(iql_run)!r}]")


def test_eval_defaults_to_the_five_episodes_of_the_readme(iql_run, capsys):
    status, out, err = marl("eval", iql_run, "--json", capsys=capsys)
    assert status == 0, err
    assert {row["episodes"] for row in json.loads(out)["rows"].values()} == {5}
    readme = (__import__("pathlib").Path(__file__).parents[1] / "README.md").read_text()
    assert "5 evaluation episodes" in readme
