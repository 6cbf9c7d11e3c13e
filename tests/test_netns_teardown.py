"""The two-node harness's faults without Ray (:mod:`policies.rllib_netns`): a run stopped by SIGTERM,
SIGINT or SIGHUP tears its namespaces down and returns only once every process it started has
ended, a detached grandchild on the host included (as the local Ray of a ``--resume`` is); a
command whose progress bar stops moving is stopped with a message that says so. The teardown
cases need root and ``ip netns`` (skipped otherwise); the stall case runs anywhere."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from policies import rllib_netns

ROOT = Path(__file__).resolve().parents[1]

#: A run that builds the namespaces, starts a command in the head's and one on the host that
#: detaches a grandchild into its own session, prints the grandchild's pid, and waits to be stopped.
RUN = r"""
import subprocess, sys, time
from policies import rllib_netns
rllib_netns.exit_on_signals()
cluster = rllib_netns.TwoNodeCluster(worker=False)
try:
    cluster._make_namespaces()
    cluster.run(["sleep", "600"], role="head")
    host = cluster.run([sys.executable, "-c", "import subprocess, sys; p = subprocess.Popen(['sleep', '600'], start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL); print(p.pid, flush=True)"], role=None)
    host.wait(timeout=30)
    print("ready", host.stdout.split()[0], *cluster.netns.values(), flush=True)
    time.sleep(600)
finally:
    cluster.close()
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state != "Z"


@pytest.mark.skipif(rllib_netns.netns_unavailable() is not None, reason=f"needs network namespaces: {rllib_netns.netns_unavailable()}")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP], ids=lambda s: s.name)
def test_every_stop_signal_tears_down_and_returns_only_when_every_process_has_ended(sig):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.Popen([sys.executable, "-c", RUN], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    line = run.stdout.readline().split()
    assert line[:1] == ["ready"], run.communicate(timeout=60)
    grandchild, namespaces = int(line[1]), line[2:]
    assert _alive(grandchild)
    run.send_signal(sig)
    _, err = run.communicate(timeout=90)
    assert run.returncode != 0 and "teardown left" not in err, err
    assert not _alive(grandchild)  # ended before the run returned, not seconds later
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert not any(name in listed for name in namespaces)


def test_a_command_whose_progress_stalls_is_stopped_saying_so():
    command = rllib_netns.Command([sys.executable, "-c", "import time; time.sleep(60)"], dict(os.environ))
    t0 = time.monotonic()
    with pytest.raises(RuntimeError) as error:
        command.wait(timeout=60, stall=1.0)
    assert time.monotonic() - t0 < 10
    assert str(error.value).startswith("no progress for 1 s (at 0 agent-steps, load average ")
    assert "the machine cannot run this now; stopped" in str(error.value)
    assert command.process.poll() is not None  # killed, not left running
    with pytest.raises(RuntimeError, match="no progress for 1 s"):
        rllib_netns.Command([sys.executable, "-c", "import time; time.sleep(60)"], dict(os.environ)).wait_for_steps(10, timeout=60, stall=1.0)
