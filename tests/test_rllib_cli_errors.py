"""``marl train --backend rllib`` errors that need no Ray: the install hint, and options on the wrong backend.

These run in the base suite too. Where Ray is installed, a stand-in ``ray`` package without
RLlib first on ``PYTHONPATH`` plays a machine without the extra.
"""

import os
import subprocess
import sys

import pytest

QUICK = ["--layout", "tiny", "--robots", "1", "--max-cycles", "20", "--no-progress"]


def marl(*args, env=None):
    return subprocess.run([sys.executable, "-m", "marl.app.cli", *args], capture_output=True, text=True, timeout=120, env={**os.environ, **(env or {})})


def test_rllib_backend_without_ray_says_how_to_install_the_extra(tmp_path):
    stand_in = tmp_path / "no_rllib"
    (stand_in / "ray").mkdir(parents=True)
    (stand_in / "ray" / "__init__.py").write_text("raise ImportError('this ray has no RLlib')\n")
    path = os.pathsep.join([str(stand_in), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    out = tmp_path / "run"
    result = marl("train", "warehouse", "--backend", "rllib", "--steps", "100", "--out", str(out), *QUICK, env={"PYTHONPATH": path})
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "marl-arena[distributed]" in result.stderr and "pip install" in result.stderr
    assert not out.exists()  # nothing written before the check


@pytest.mark.parametrize(
    "args, message",
    [
        (["--env-runners", "2"], "--env-runners: only with --backend rllib"),
        (["--address", "127.0.0.1:6379"], "--address: only with --backend rllib"),
        (["--backend", "sb3", "--envs-per-runner", "2"], "--envs-per-runner: only with --backend rllib"),
        (["--backend", "rllib", "--algo", "iql"], "--algo: --backend rllib trains ppo only"),
        (["--backend", "rllib", "--env-runners", "-1"], "--env-runners: must be an integer >= 0"),
        (["--backend", "rllib", "--envs-per-runner", "0"], "--envs-per-runner: must be an integer >= 1"),
    ],
)
def test_backend_options_are_checked(tmp_path, args, message):
    out = tmp_path / "run"
    result = marl("train", "warehouse", *args, "--steps", "100", "--out", str(out), *QUICK)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()
