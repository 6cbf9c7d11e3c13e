"""``marl train --backend rllib``: real Ray RLlib runs on a local Ray and on a head joined by address.

Skipped when Ray RLlib is not installed (the extra ``marl-arena[distributed]``); CI installs it.
Every Ray process here listens on 127.0.0.1 only, writes under a short temporary RAY_TMPDIR,
authenticates with a token of the test's own (nothing is written to ~/.ray), and reports no
usage stats. Training runs go through the ``marl`` command in a subprocess, like a user's.
"""

import importlib.util
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

# Ray reads some switches when it is imported: set them before the importorskip below.
# Short (Ray's Unix sockets live under it); Ray creates it, the module fixture removes it.
_RAY_TMPDIR = f"/tmp/rt-{os.getpid()}-{secrets.token_hex(3)}"
RAY_ENV = {
    "RAY_TMPDIR": _RAY_TMPDIR,
    "RAY_USAGE_STATS_ENABLED": "0",
    "RAY_AUTH_MODE": "token",
    "RAY_AUTH_TOKEN": secrets.token_hex(32),
    # Ray's single-node switch: node address 127.0.0.1, every server bound to loopback.
    "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
}
if importlib.util.find_spec("ray") is not None:  # (looked up, not imported)
    os.environ.update(RAY_ENV)

pytest.importorskip("ray.rllib", reason="Ray RLlib is the optional extra marl-arena[distributed]")

from policies.rllib_backend import RLlibPPO  # noqa: E402
from policies.rllib_env import ArenaMultiAgentEnv  # noqa: E402

WAREHOUSE = ["--layout", "garment", "--robots", "2", "--max-cycles", "100"]
HIDE_AND_SEEK = ["--hiders", "1", "--seekers", "1", "--boxes", "1", "--rays", "8", "--max-cycles", "60"]
QUICK = ["--eval-episodes", "1", "--gif-steps", "10", "--no-progress"]
ROLLOUT = 1024  # env steps per PPO iteration: PPOConfig n_steps * n_envs, as on SB3


def marl(*args, timeout=300, env=None):
    return subprocess.run(
        [sys.executable, "-m", "marl.app.cli", *args],
        capture_output=True, text=True, timeout=timeout, env={**os.environ, **RAY_ENV, **(env or {})},
    )


@pytest.fixture(scope="module", autouse=True)
def ray_tmpdir():
    yield Path(_RAY_TMPDIR)
    shutil.rmtree(_RAY_TMPDIR, ignore_errors=True)


def _sessions(tmpdir: Path) -> list[Path]:
    return sorted(p for p in (tmpdir / "ray").glob("session_*") if p.name != "session_latest")


# --- the env wrapper (no Ray cluster needed) -----------------------------------------------------


@pytest.mark.parametrize(
    "name, kwargs",
    [
        ("warehouse", {"layout": "garment", "n_robots": 3, "max_cycles": 7}),
        ("hide_and_seek", {"n_hiders": 2, "n_seekers": 1, "n_boxes": 1, "n_rays": 8, "max_cycles": 9}),
    ],
)
def test_multi_agent_env_keeps_agent_order_shrinks_agents_and_renders(name, kwargs):
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    from envs.registry import make_parallel_env

    env = ArenaMultiAgentEnv({"env": name, "env_kwargs": {**kwargs, "render_mode": "rgb_array"}})
    parallel = make_parallel_env(name, kwargs)
    assert env.possible_agents == list(parallel.possible_agents)  # the env's order, not a set's
    assert ArenaMultiAgentEnv({"env": name, "env_kwargs": kwargs}).possible_agents == env.possible_agents
    for agent in env.possible_agents:
        assert env.observation_spaces[agent] == parallel.observation_space(agent)
        assert env.action_spaces[agent] == parallel.action_space(agent)
    check_multiagent_environments(env)  # RLlib's own checks of a MultiAgentEnv

    observations, infos = env.reset(seed=3)
    assert list(observations) == env.agents == env.possible_agents and set(infos) <= set(observations)
    expected, _ = parallel.reset(seed=3)
    for a in observations:
        np.testing.assert_array_equal(observations[a], expected[a])
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3

    steps = 0
    while env.agents:
        actions = {a: env.action_spaces[a].sample() for a in env.agents}
        _, rewards, terminations, truncations, _ = env.step(actions)
        steps += 1
        assert set(rewards) == set(actions)
        if env.agents:
            assert not terminations["__all__"] and not truncations["__all__"]
    assert steps == kwargs["max_cycles"]
    assert env.agents == []  # shrinks at the end of the episode
    assert truncations["__all__"] and not terminations["__all__"]  # a time limit is a truncation
    env.close()


def test_damaged_or_missing_policy_file_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="no file at"):
        RLlibPPO.load(tmp_path / "nothing.zip")
    bad = tmp_path / "policy.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable RLlib policy"):
        RLlibPPO.load(bad)


def test_budgets_count_whole_iterations_including_an_uneven_split_over_env_copies():
    from policies.registry import budget
    from policies.training import TrainSpec

    def spec(runners: int, per_runner: int, steps: int) -> TrainSpec:
        return TrainSpec(env="warehouse", env_kwargs={"layout": "garment", "n_robots": 2}, algo="rllib-ppo", steps=steps,
                         algo_config={"env_runners": runners, "envs_per_runner": per_runner})  # fmt: skip

    assert budget(spec(1, 2, 100)) == ROLLOUT * 2  # 1024 env steps split 512 + 512, two robots
    assert budget(spec(1, 2, ROLLOUT * 2 + 1)) == ROLLOUT * 4
    # three copies: fragments of ceil(1024 / 3) = 342 env steps, so an iteration samples 1026
    assert budget(spec(3, 1, 100)) == 1026 * 2


# --- training runs on a local Ray ----------------------------------------------------------------


def test_warehouse_two_iterations_checkpoint_resume_eval_render(tmp_path):
    out = tmp_path / "run"
    steps = 2 * ROLLOUT * 2  # agent-steps: 2 iterations of 1024 env steps, 2 robots
    result = marl(
        "train", "warehouse", "--backend", "rllib", "--steps", str(steps), "--checkpoint-every", str(ROLLOUT * 2),
        "--env-runners", "1", "--envs-per-runner", "2", "--out", str(out), *WAREHOUSE, *QUICK,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "Traceback" not in result.stderr
    for name in ("run.json", "policy.zip", "metrics.json", "learning_curve.png", "evaluation.md", "episode.gif", "checkpoint/policy.zip", "checkpoint/progress.json"):
        assert (out / name).is_file(), name
    assert (out / "checkpoint" / "rllib").is_dir()
    assert any((out / "tb").rglob("events.out.tfevents*"))
    spec = json.loads((out / "run.json").read_text())["spec"]
    assert spec["algo"] == "rllib-ppo" and spec["algo_config"] == {"env_runners": 1, "envs_per_runner": 2}
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["agent_steps"] == steps  # --steps counts agent-steps, converted to whole env-step rollouts
    curve = metrics["curve"]
    # 2 iterations x 1024 env steps in 100-step episodes: at least 2 x 10 finished episodes, each
    # recorded with the warehouse's headline figure at the agent-step count of its iteration.
    assert len(curve) >= 18
    assert {r["agent_steps"] for r in curve} == {ROLLOUT * 2, steps}
    assert all(set(r) == {"agent_steps", "episode_return", "deliveries"} for r in curve)
    assert set(metrics["evaluation"]["rows"]) == {"trained (rllib-ppo)", "random", "value iteration (each robot alone)", "fleet planner (cooperative A*)"}
    assert "| trained (rllib-ppo) |" in result.stdout

    # the saved policy reloads without a Ray cluster and acts for every agent
    policy = RLlibPPO.load(out / "policy.zip")
    from envs.registry import make_parallel_env

    env = make_parallel_env("warehouse", spec["env_kwargs"])
    observations, _ = env.reset(seed=0)
    actions = policy.act(observations)
    assert list(actions) == list(observations) and all(env.action_space(a).contains(x) for a, x in actions.items())
    assert policy.act(observations) == actions  # deterministic acting is deterministic
    sampled = policy.act(observations, deterministic=False)
    assert all(env.action_space(a).contains(x) for a, x in sampled.items())

    # resume from the checkpoint (RLlib's Algorithm state) to a larger budget
    result = marl("train", "warehouse", "--backend", "rllib", "--steps", str(steps + ROLLOUT * 2), "--out", str(out), "--resume", *WAREHOUSE, *QUICK)
    assert result.returncode == 0, result.stderr[-3000:]
    resumed = json.loads((out / "metrics.json").read_text())
    assert resumed["resumed_from_agent_steps"] == steps and resumed["agent_steps"] == steps + ROLLOUT * 2
    assert resumed["curve"][: len(curve)] == curve and len(resumed["curve"]) > len(curve)

    result = marl("eval", str(out), "--episodes", "1", "--json")
    assert result.returncode == 0, result.stderr[-3000:]
    assert json.loads(result.stdout)["rows"]["trained (rllib-ppo)"]["episodes"] == 1
    frames = tmp_path / "frames"
    result = marl("render", "warehouse", "--policy", str(out), "--steps", "5", "--out", str(frames), "--no-mp4", *WAREHOUSE)
    assert result.returncode == 0, result.stderr[-3000:]
    assert (frames / "episode.gif").is_file() and len(list(frames.glob("frame_*.png"))) == 6


def test_hide_and_seek_one_iteration_sampling_in_the_driver_then_eval(tmp_path):
    out = tmp_path / "run"
    result = marl("train", "hide_and_seek", "--backend", "rllib", "--steps", "100", "--env-runners", "0", "--envs-per-runner", "1", "--out", str(out), *HIDE_AND_SEEK, *QUICK)
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["agent_steps"] == ROLLOUT * 2  # one whole rollout: 1024 env steps x 2 agents
    assert "--steps 100: rllib-ppo trains in pieces of 2,048 agent-steps" in result.stderr  # said before training
    assert metrics["curve"] and all("hidden_fraction" in r for r in metrics["curve"])
    assert set(metrics["evaluation"]["rows"]) == {
        "trained vs trained", "trained vs random", "random vs trained", "random vs random",
        "trained vs chasing", "trained vs raiding", "trained vs raiding-around-boxes", "hiding vs trained", "fort-building vs trained",
    }  # fmt: skip
    result = marl("eval", str(out), "--episodes", "1")
    assert result.returncode == 0, result.stderr[-3000:]
    assert "trained vs trained" in result.stdout


# --- joining a running head by address -----------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop_group(process: subprocess.Popen, grace: float = 5.0) -> None:
    """SIGTERM to the head's own process group (ray start --block and everything it started),
    SIGKILL to whatever is left after ``grace`` seconds. Never ``ray stop``: it would stop
    every Ray process of this user on the machine, not only this test's."""
    try:
        os.killpg(process.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline and _group_alive(process.pid):
        process.poll()
        time.sleep(0.5)
    if _group_alive(process.pid):  # Ray's GCS takes ~30 s to stop gracefully; this head is throwaway
        os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return subprocess.run(["pgrep", "-g", str(pgid)], capture_output=True).returncode == 0 and any(
        _state(pid) != "Z" for pid in subprocess.run(["pgrep", "-g", str(pgid)], capture_output=True, text=True).stdout.split()
    )


def _state(pid: str) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return "Z"


def _listening_addresses(pgid: int) -> set[str]:
    """Local addresses of the TCP sockets the processes of group ``pgid`` listen on."""
    pids = set(subprocess.run(["pgrep", "-g", str(pgid)], capture_output=True, text=True).stdout.split())
    listening = subprocess.run(["ss", "-Hltnp"], capture_output=True, text=True).stdout.splitlines()
    addresses = set()
    for line in listening:
        if any(f"pid={pid}," in line for pid in pids):
            address = line.split()[3].rsplit(":", 1)[0].strip("[]")
            addresses.add(address.removeprefix("::ffff:"))  # an IPv4-mapped IPv6 socket is still 127.0.0.1
    return addresses


def test_train_joins_a_head_started_by_address(tmp_path):
    tmpdir = Path(tempfile.mkdtemp(prefix="rh-", dir="/tmp"))
    env = {**os.environ, **RAY_ENV, "RAY_TMPDIR": str(tmpdir)}
    port = _free_port()
    ray_cli = str(Path(sys.executable).with_name("ray"))
    head = subprocess.Popen(
        [ray_cli, "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2",
         "--include-dashboard=false", "--disable-usage-stats"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 90
        while subprocess.run([ray_cli, "status", f"--address=127.0.0.1:{port}"], env=env, capture_output=True).returncode != 0:
            assert head.poll() is None, "ray start --head exited"
            assert time.monotonic() < deadline, "the head did not come up in 90 s"
            time.sleep(1)
        if shutil.which("ss"):
            assert _listening_addresses(head.pid) <= {"127.0.0.1"}  # loopback only
        out = tmp_path / "run"
        result = marl(
            "train", "warehouse", "--backend", "rllib", "--address", f"127.0.0.1:{port}", "--steps", "100",
            "--out", str(out), *WAREHOUSE, *QUICK, env={"RAY_TMPDIR": str(tmpdir)},
        )
        assert result.returncode == 0, result.stderr[-3000:]
        assert json.loads((out / "metrics.json").read_text())["agent_steps"] == ROLLOUT * 2
        assert len(_sessions(tmpdir)) == 1  # the driver joined the head's session, started no Ray of its own
        assert head.poll() is None  # the head outlives the driver
    finally:
        _stop_group(head)
        shutil.rmtree(tmpdir, ignore_errors=True)
    assert not _group_alive(head.pid)


def test_wrong_address_is_a_clear_error_and_writes_no_run(tmp_path):
    out = tmp_path / "run"
    result = marl("train", "warehouse", "--backend", "rllib", "--address", f"127.0.0.1:{_free_port()}", "--steps", "100", "--out", str(out), *WAREHOUSE, *QUICK, timeout=60)
    assert result.returncode == 2
    assert "--address: cannot join the Ray cluster at" in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()
