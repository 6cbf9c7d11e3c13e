"""``marl train --backend rllib --address`` on two real Ray nodes, one of them lost mid-run.

The cluster is :class:`policies.rllib_netns.TwoNodeCluster`: a head at 10.77.15.1 and a worker node at
10.77.15.2, each in its own network and PID namespace, joined by a veth pair, with token
authentication; the driver runs in the head's namespace, as on a real head machine. Skipped
where network namespaces cannot be made (not root, no ``ip netns``) or Ray RLlib is not
installed. The tests run in order on one cluster: one iteration with an env runner on each
node; the worker node killed mid-run (the run finishes on the head, ``marl eval`` reads it);
the head killed mid-run (one clear line, the checkpoint resumes on a local Ray); then the
teardown must leave no namespace and no process behind.

The file takes about 3 minutes on our shared 2-core machine (5 under a load average of 13).
To keep it there, the nodes detect a dead peer in about 3 s
(``RAY_health_check_period_ms=1000``, 3 failures; Ray's defaults take about 15 s) and the
driver gives up on a lost head after 5 s (``RAY_gcs_rpc_server_reconnect_timeout_s``;
default 60 s). ``benchmarks/tools/two_node_ray.py`` measures the defaults.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from policies import rllib_netns

pytest.importorskip("ray.rllib", reason="Ray RLlib is the optional extra marl-arena[distributed]")

_WHY_NOT = rllib_netns.netns_unavailable()
pytestmark = pytest.mark.skipif(_WHY_NOT is not None, reason=f"two Ray nodes need network namespaces: {_WHY_NOT}")

HEAD, WORKER = rllib_netns.HEAD_IP, rllib_netns.WORKER_IP
ITERATION = 1024 * 2  # agent-steps per PPO iteration: 1024 env steps x 2 robots
WAREHOUSE = ["--layout", "garment", "--robots", "2", "--max-cycles", "100"]
QUICK = ["--eval-episodes", "1", "--gif-steps", "10"]
FAST_DETECTION = {"RAY_health_check_period_ms": "1000", "RAY_health_check_failure_threshold": "3", "RAY_health_check_timeout_ms": "1000"}


def train(cluster, out: Path, steps: int, *extra: str, env=None):
    return cluster.marl(
        "train", "warehouse", "--backend", "rllib", "--address", rllib_netns.ADDRESS, "--env-runners", "2",
        "--steps", str(steps), "--out", str(out), *WAREHOUSE, *QUICK, *extra, env=env,
    )


def runners_of_last_job(cluster) -> dict[str, list[dict]]:
    history = cluster.runner_history()
    job = max(entries[0]["job"] for entries in history.values())
    return {actor: entries for actor, entries in history.items() if entries[0]["job"] == job}


@pytest.fixture(scope="module")
def cluster():
    with rllib_netns.TwoNodeCluster(head_cpus=2, worker_cpus=2, node_env=FAST_DETECTION) as built:
        yield built


def _plain(address: str) -> str:
    return address.strip("[]").removeprefix("::ffff:")


def test_one_iteration_places_env_runners_on_both_nodes_over_the_veth_only(cluster, tmp_path):
    assert {n["ip"] for n in cluster.snapshots[-1]["nodes"] if n["alive"]} == {HEAD, WORKER}
    result = train(cluster, tmp_path / "run", 100, "--no-progress")
    assert result.wait(timeout=300) == 0, result.stderr[-3000:]
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["agent_steps"] == ITERATION
    runners = runners_of_last_job(cluster)
    assert len(runners) == 2
    ran_on = {e["node_ip"] for entries in runners.values() for e in entries if e["state"] == "ALIVE"}
    assert ran_on == {HEAD, WORKER}  # Ray's GCS actor table: one env runner on each node
    for role, ip in (("head", HEAD), ("worker", WORKER)):
        interfaces = cluster.interfaces(role)
        assert sorted(interfaces["addresses"]) == sorted(["127.0.0.1/8", f"{ip}/30"])
        assert interfaces["routes"] == [r for r in interfaces["routes"] if r.startswith("10.77.15.0/30 ")]  # no default route
        peers = {_plain(p) for p in cluster.sockets(role)["connected_peers"]}
        assert peers <= {HEAD, WORKER, "127.0.0.1"}


def test_worker_node_lost_mid_run_the_run_finishes_on_the_head(cluster, tmp_path):
    out, steps = tmp_path / "run", 12 * ITERATION
    result = train(cluster, out, steps)
    result.wait_for_steps(ITERATION, timeout=300)
    killed = cluster.kill("worker")
    assert result.wait(timeout=600) == 0, result.stderr[-3000:]
    assert "Traceback" not in result.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["agent_steps"] == steps  # the whole budget, though a node was lost
    seen = [s for _, s in result.progress]
    assert seen == sorted(seen) and seen[-1] == steps and any(t > killed for t, _ in result.progress)  # it went on after the loss
    for name in ("policy.zip", "evaluation.md", "learning_curve.png", "episode.gif", "checkpoint/rllib"):
        assert (out / name).exists(), name
    assert cluster.node_death_time(WORKER) is not None  # Ray marked the worker node dead
    runners = runners_of_last_job(cluster)
    # The runner that lived on the worker node (its first entry may be from before it was placed,
    # with no node yet, so every entry counts: ALIVE on the worker before the loss).
    lost = [entries for entries in runners.values()
            if any(e["state"] == "ALIVE" and e["node_ip"] == WORKER and e["restarts"] == 0 for e in entries)]  # fmt: skip
    assert len(lost) == 1, runners
    # the lost env runner, recreated by Ray (one restart) on the remaining node, the head
    assert any(e["state"] == "ALIVE" and e["restarts"] >= 1 and e["node_ip"] == HEAD for e in lost[0])
    evaluation = subprocess.run(
        [sys.executable, "-m", "marl.app.cli", "eval", str(out), "--episodes", "1", "--json"],
        capture_output=True, text=True, timeout=300, env=cluster.env,
    )
    assert evaluation.returncode == 0, evaluation.stderr[-3000:]
    assert json.loads(evaluation.stdout)["rows"]["trained (rllib-ppo)"]["episodes"] == 1


def test_head_lost_mid_run_one_clear_line_then_resume_on_a_local_ray(cluster, tmp_path):
    out, steps = tmp_path / "run", 12 * ITERATION
    result = train(cluster, out, steps, "--checkpoint-every", str(ITERATION), env={"RAY_gcs_rpc_server_reconnect_timeout_s": "5"})
    result.wait_for_steps(2 * ITERATION, timeout=300)
    cluster.kill("head")
    assert result.wait(timeout=120) == 2
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("marl train: error: --address: lost the Ray cluster at '10.77.15.1:6379' during training")
    assert "is intact in" in last and "--resume" in last and "Traceback" not in result.stderr
    checkpoint = json.loads((out / "checkpoint" / "progress.json").read_text())["agent_steps"]
    assert ITERATION <= checkpoint < steps and f"({checkpoint:,} agent-steps)" in last

    resumed = subprocess.run(
        [sys.executable, "-m", "marl.app.cli", "train", "warehouse", "--backend", "rllib", "--out", str(out), "--resume",
         "--steps", str(checkpoint + ITERATION), "--no-progress"],
        capture_output=True, text=True, timeout=600, env={**cluster.env, "RAY_TMPDIR": str(cluster.workdir / "l")},
    )
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["resumed_from_agent_steps"] == checkpoint and metrics["agent_steps"] == checkpoint + ITERATION


def test_teardown_leaves_no_namespace_and_no_process(cluster):
    inodes = {kind: set(found) for kind, found in cluster._inodes.items()}
    assert len(inodes["net"]) == 2 and len(inodes["pid"]) == 2
    report = cluster.close()
    assert report["namespaces_left"] == [] and report["processes_left"] == []
    assert report["seconds"] < 60
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert not any(name in listed for name in cluster.netns.values())
    assert rllib_netns.processes_in(inodes) == []
    assert all(command.process.poll() is not None for command in cluster.commands)
    assert not cluster.workdir.exists()
