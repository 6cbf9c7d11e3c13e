"""A real two-node Ray cluster on one Linux machine: two network namespaces joined by a veth pair.

The harness of ``benchmarks/tools/two_node_ray.py`` and ``tests/test_two_node_ray.py``, and a way to try
the two-node recipe of ``docs/distributed.md`` on one machine; needs root (or CAP_SYS_ADMIN +
CAP_NET_ADMIN), ``ip netns`` (iproute2) and ``unshare`` (util-linux), and Ray (the ``distributed``
extra) on the nodes. It imports nothing of the project: the nodes and the drivers it starts
(``marl train --backend rllib --address ...``) do.

What :class:`TwoNodeCluster` builds:

- two network namespaces, ``m2n-<pid>-head`` and ``m2n-<pid>-worker`` (``<pid>`` is this
  process's, so two runs never share names), each with its loopback and one end of a veth
  pair, addressed ``10.77.15.1/30`` and ``10.77.15.2/30``; no other interface and no default
  route, so every byte the cluster sends goes over the veth pair or a loopback;
- a Ray head in the first (``ray start --head --node-ip-address=10.77.15.1``) and a worker
  node in the second (``ray start --address=10.77.15.1:6379 --node-ip-address=10.77.15.2``),
  each with its own ``--temp-dir``, both with token authentication (``RAY_AUTH_MODE=token``,
  one fresh ``RAY_AUTH_TOKEN`` shared by the nodes, the driver and the monitor), the ports of
  ``docs/distributed.md`` pinned;
- each node in its own PID namespace (``unshare --pid --fork --kill-child --mount-proc``):
  SIGKILL to the ``unshare`` process kills the namespace's first process, and with it the
  kernel ends every process of the node at once, including the ``DashboardAgent`` and
  ``RuntimeEnvAgent`` that outlive a killed raylet. ``ray stop`` is never used (it ends
  every Ray process on the machine). The node processes also die with this process
  (``PR_SET_PDEATHSIG``), should it be killed without a chance to tear down;
- a monitor in the head's namespace: a second Ray driver that prints Ray's node table and
  the env-runner actors of the GCS actor table (node, state, restarts) as JSON lines
  whenever they change, so the caller sees which node each env runner runs on and when a
  node dies or a runner is recreated.

:meth:`TwoNodeCluster.close` (also on any exception, via ``with``) ends every process it
started by its id, then whatever is still in the namespaces (``ip netns pids``) or carries the
cluster's mark ``M2N_CLUSTER=<id>`` in its environment (inherited by all they start, such as the
local Ray a host-side ``--resume`` detaches), deletes the namespaces, and returns only once
none of them is left (verified in bounded time; it raises if anything is). The stop signals
are held back meanwhile; :func:`exit_on_signals` makes SIGTERM and SIGHUP tear down as Ctrl-C
does. Namespaces of a run killed outright (``m2n-<pid>-*``, ``<pid>`` gone) are removed first.
``Command.wait(..., stall=s)`` stops a training whose progress bar has not moved for ``s``
seconds, saying so, instead of running into its overall timeout.
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HEAD_IP, WORKER_IP, PREFIX = "10.77.15.1", "10.77.15.2", 30
GCS_PORT = 6379
ADDRESS = f"{HEAD_IP}:{GCS_PORT}"
# The ports of docs/distributed.md (step 3), pinned on both nodes.
NODE_PORTS = [
    "--node-manager-port=6380", "--object-manager-port=6381", "--runtime-env-agent-port=6382",
    "--dashboard-agent-grpc-port=6383", "--dashboard-agent-listen-port=6384", "--metrics-export-port=6385",
    "--min-worker-port=10002", "--max-worker-port=10100",
]
NAME_PATTERN = re.compile(r"^m2n-(\d+)-(head|worker|probe)$")
RAY_CLI = str(Path(sys.executable).with_name("ray"))
#: The folder that holds the project's packages, put on the nodes' PYTHONPATH.
REPO = Path(__file__).resolve().parent.parent
#: This module, run as the monitor (``python -m policies.rllib_netns --watch ADDRESS``).
MODULE = "policies.rllib_netns"


def netns_unavailable() -> str | None:
    """Why network namespaces cannot be made here (None when they can)."""
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    for tool in ("ip", "unshare"):
        if shutil.which(tool) is None:
            return f"no `{tool}` command"
    probe = f"m2n-{os.getpid()}-probe"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"`ip netns add` failed: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "delete", probe], capture_output=True)
    return None


_PRCTL = ctypes.CDLL(None, use_errno=True).prctl  # looked up here, not in the forked child


def _die_with_parent() -> None:
    """preexec_fn: SIGKILL this child when the thread that started it ends (prctl PR_SET_PDEATHSIG;
    every Popen here runs in the caller's main thread)."""
    _PRCTL(1, signal.SIGKILL)


def _ip(*args: str) -> str:
    result = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    if result.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {result.stderr.strip()}")
    return result.stdout


def _netns_names() -> list[str]:
    return [line.split()[0] for line in _ip("netns", "list").splitlines() if line.strip()]


def _netns_pids(name: str) -> list[int]:
    result = subprocess.run(["ip", "netns", "pids", name], capture_output=True, text=True, timeout=30)
    return [int(p) for p in result.stdout.split()] if result.returncode == 0 else []


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state != "Z"


def _ns_inode(path: str) -> int | None:
    try:
        return os.stat(path).st_ino
    except OSError:
        return None


def processes_in(namespace_inodes: dict[str, set[int]]) -> list[int]:
    """Live processes whose net (``"net"``) or PID (``"pid"``) namespace is one of the given inodes."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        pid = int(entry.name)
        for kind, inodes in namespace_inodes.items():
            if inodes and _ns_inode(f"/proc/{pid}/ns/{kind}") in inodes and _alive(pid):
                found.append(pid)
                break
    return sorted(found)


#: The environment variable that marks every process a cluster starts (and their descendants).
MARK = "M2N_CLUSTER"

#: The signals a run is stopped by (Ctrl-C, a timeout, a closed terminal): each tears the cluster down.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def marked_processes(mark: str) -> list[int]:
    """Live processes (other than this one) whose environment holds ``M2N_CLUSTER=<mark>``."""
    needle = f"{MARK}={mark}".encode() + b"\0"
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / "environ").read_bytes() + b"\0"
        except OSError:  # gone, or a kernel thread
            continue
        if needle in environ and _alive(int(entry.name)):
            found.append(int(entry.name))
    return sorted(found)


def exit_on_signals() -> None:
    """SIGTERM and SIGHUP raise SystemExit(128 + signal) in the main thread, as SIGINT raises
    KeyboardInterrupt, so that ``with TwoNodeCluster(...)`` tears down on each of them."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, lambda number, frame: sys.exit(128 + number))


def _kill_until_gone(alive, deadline: float) -> list[int]:
    """SIGKILL the processes ``alive()`` lists until it lists none or ``deadline`` passes; those left."""
    left = alive()
    while left and time.monotonic() < deadline:
        for pid in left:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        time.sleep(0.2)
        left = alive()
    return left


def _kill_netns(name: str, deadline: float) -> None:
    """SIGKILL every process in network namespace ``name`` (all of them ours), then delete it."""
    _kill_until_gone(lambda: [p for p in _netns_pids(name) if _alive(p)], deadline)
    subprocess.run(["ip", "netns", "delete", name], capture_output=True, timeout=30)


def remove_stale_namespaces() -> list[str]:
    """Delete ``m2n-<pid>-*`` namespaces whose owner process is gone (a run killed outright)."""
    removed = []
    for name in _netns_names():
        match = NAME_PATTERN.match(name)
        if match and not _alive(int(match.group(1))):
            _kill_netns(name, time.monotonic() + 20)
            removed.append(name)
    return removed


class _Node:
    """One ``ray start --block`` in its own network and PID namespaces."""

    def __init__(self, role: str, netns: str, ip: str, args: list[str], env: dict, temp_dir: Path, log: Path):
        self.role, self.netns, self.ip, self.temp_dir = role, netns, ip, temp_dir
        command = [
            "ip", "netns", "exec", netns, "unshare", "--pid", "--fork", "--kill-child", "--mount-proc",
            RAY_CLI, "start", "--block", f"--node-ip-address={ip}", f"--temp-dir={temp_dir}",
            "--disable-usage-stats", *NODE_PORTS, *args,
        ]
        with open(log, "ab") as out:
            self.process = subprocess.Popen(
                command, env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                start_new_session=True, preexec_fn=_die_with_parent,
            )
        self.pid_ns_inode = self._pid_namespace(timeout=10)

    def _pid_namespace(self, timeout: float) -> int | None:
        """The inode of the node's PID namespace (that of unshare's one child, the namespace's init)."""
        deadline = time.monotonic() + timeout
        own = _ns_inode("/proc/self/ns/pid")
        while time.monotonic() < deadline and self.process.poll() is None:
            try:
                children = Path(f"/proc/{self.process.pid}/task/{self.process.pid}/children").read_text().split()
            except FileNotFoundError:
                children = []
            for child in children:
                inode = _ns_inode(f"/proc/{child}/ns/pid")
                if inode is not None and inode != own:
                    return inode
            time.sleep(0.05)
        return None

    def kill(self) -> float:
        """SIGKILL the node's namespace (every process of it, at once); the time it was sent."""
        sent = time.time()
        for send in (lambda: os.kill(self.process.pid, signal.SIGKILL), lambda: os.killpg(self.process.pid, signal.SIGKILL)):
            try:
                send()
            except ProcessLookupError:
                pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        return sent


class Command:
    """A command running in a namespace (or on the host) with its output gathered and, for
    ``marl train``, its progress bar read as ``(time, agent_steps)`` updates."""

    _BAR = re.compile(r"^train .*?(?:(\d+)/\d+|(\d+)agent-step) \[")  # marl train's bar, within or past its total

    def __init__(self, argv: list[str], env: dict, netns: str | None = None, cwd: Path | None = None, on_line=None):
        prefix = ["ip", "netns", "exec", netns] if netns else []
        self.started = time.time()
        self.process = subprocess.Popen(
            [*prefix, *argv], env=env, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
            start_new_session=True, preexec_fn=_die_with_parent,
        )
        self.progress: list[tuple[float, int]] = []
        self._out, self._err = [], []
        self.ended: float | None = None
        self._threads = [
            threading.Thread(target=self._read, args=(self.process.stdout, self._out, on_line), daemon=True),
            threading.Thread(target=self._read, args=(self.process.stderr, self._err, self._bar_line), daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    def _read(self, stream, chunks: list, on_line) -> None:
        pending = ""
        while True:
            data = stream.read1(65536)
            if not data:
                break
            text = data.decode(errors="replace")
            chunks.append(text)
            if on_line is not None:
                pending += text
                *lines, pending = re.split(r"[\r\n]", pending)
                for line in lines:
                    on_line(line)

    def _bar_line(self, line: str) -> None:
        match = self._BAR.search(line)
        if match:
            steps = int(match.group(1) or match.group(2))
            if not self.progress or steps != self.progress[-1][1]:
                self.progress.append((time.time(), steps))

    @property
    def stdout(self) -> str:
        return "".join(self._out)

    @property
    def stderr(self) -> str:
        return "".join(self._err)

    def _stalled(self, stall: float | None) -> bool:  # ``stall`` s since the last progress update (or the start)
        last = self.progress[-1][0] if self.progress else self.started
        return stall is not None and time.time() - last > stall

    def _stop_stalled(self, stall: float) -> None:
        self.kill()
        steps = self.progress[-1][1] if self.progress else 0
        raise RuntimeError(
            f"no progress for {stall:.0f} s (at {steps:,} agent-steps, load average {os.getloadavg()[0]:.1f} on "
            f"{os.cpu_count()} CPUs): the machine cannot run this now; stopped (run it on a quieter machine)"
        )

    def wait(self, timeout: float, stall: float | None = None) -> int:
        """The exit status within ``timeout`` s (else killed, TimeoutError); ``stall``: stop sooner,
        with a RuntimeError saying so, once the progress bar has not moved for that many seconds."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                code = self.process.wait(timeout=min(1.0, max(0.0, deadline - time.monotonic())))
                break
            except subprocess.TimeoutExpired:
                if time.monotonic() >= deadline:
                    self.kill()
                    raise TimeoutError(f"{self.process.args[-1]!r}... did not end within {timeout:.0f} s") from None
                if self._stalled(stall):
                    self._stop_stalled(stall)
        self.ended = self.ended or time.time()
        for thread in self._threads:
            thread.join(timeout=10)
        return code

    def wait_for_steps(self, steps: int, timeout: float, stall: float | None = None) -> float:
        """Block until the progress bar shows ``steps`` agent-steps; the time it did (``stall``: as in :meth:`wait`)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.progress and self.progress[-1][1] >= steps:
                return self.progress[-1][0]
            if self.process.poll() is not None:
                raise RuntimeError(f"the command ended (status {self.process.returncode}) before {steps} agent-steps:\n{self.stderr[-2000:]}")
            if self._stalled(stall):
                self._stop_stalled(stall)
            time.sleep(0.05)
        raise TimeoutError(f"no {steps} agent-steps within {timeout:.0f} s")

    def kill(self) -> None:
        try:
            os.killpg(self.process.pid, signal.SIGKILL)  # the command and every process it started
        except ProcessLookupError:
            pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass


class TwoNodeCluster:
    """Two Ray nodes in two network namespaces (see the module docstring). Use it with ``with``."""

    def __init__(self, head_cpus: int = 2, worker_cpus: int = 2, worker: bool = True, node_env: dict | None = None, workdir: Path | None = None):
        """``node_env``: extra environment of the two nodes only (e.g. Ray's ``RAY_health_check_*`` settings)."""
        self.head_cpus, self.worker_cpus, self.with_worker = head_cpus, worker_cpus, worker
        self.node_env = dict(node_env or {})
        self.tag = str(os.getpid())
        self.netns = {"head": f"m2n-{self.tag}-head", "worker": f"m2n-{self.tag}-worker"}
        self.ips = {"head": HEAD_IP, "worker": WORKER_IP}
        self.workdir = Path(workdir or tempfile.mkdtemp(prefix=f"m2n-{self.tag}-", dir="/tmp"))
        self.token = secrets.token_hex(32)
        self.mark = f"{self.tag}-{secrets.token_hex(4)}"  # in the environment of everything it starts
        inherited = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}  # no switch, tmpdir or token of another's
        self.env = {
            **inherited,
            "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": self.token, "RAY_USAGE_STATS_ENABLED": "0",
            "PYTHONPATH": os.pathsep.join([str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]),
            "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy", MARK: self.mark,
        }
        self.nodes: dict[str, _Node] = {}
        self.commands: list[Command] = []
        self.snapshots: list[dict] = []
        self._inodes: dict[str, set[int]] = {"net": set(), "pid": set()}
        self.monitor: Command | None = None
        self.closed = None

    # --- building ---------------------------------------------------------------------------------

    def __enter__(self) -> "TwoNodeCluster":
        try:
            self.start(worker=self.with_worker)
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self, worker: bool = True, timeout: float = 120) -> None:
        self.stale_removed = remove_stale_namespaces()
        self._make_namespaces()
        self.nodes["head"] = self._node("head", [f"--head", f"--port={GCS_PORT}", f"--num-cpus={self.head_cpus}", "--include-dashboard=false"])
        self.monitor = self.run([sys.executable, "-m", MODULE, "--watch", ADDRESS], role="head")
        self.wait_for(lambda s: self._alive_ips(s) == {HEAD_IP}, timeout, "the head did not come up")
        if worker:
            self.start_worker(timeout)

    def start_worker(self, timeout: float = 120) -> None:
        self.nodes["worker"] = self._node("worker", [f"--address={ADDRESS}", f"--num-cpus={self.worker_cpus}"])
        self.wait_for(lambda s: WORKER_IP in self._alive_ips(s), timeout, "the worker node did not join")

    def _make_namespaces(self) -> None:
        veth = {role: f"m2n{self.tag}{role[0]}" for role in self.netns}
        for role, name in self.netns.items():
            _ip("netns", "add", name)
            self._inodes["net"].add(os.stat(f"/run/netns/{name}").st_ino)
        _ip("link", "add", veth["head"], "type", "veth", "peer", "name", veth["worker"])
        for role, name in self.netns.items():
            _ip("link", "set", veth[role], "netns", name)
            _ip("-n", name, "addr", "add", f"{self.ips[role]}/{PREFIX}", "dev", veth[role])
            _ip("-n", name, "link", "set", "lo", "up")
            _ip("-n", name, "link", "set", veth[role], "up")

    def _node(self, role: str, args: list[str]) -> _Node:
        temp_dir = self.workdir / role[0]  # short: Ray's Unix sockets live under it
        node = _Node(role, self.netns[role], self.ips[role], args, {**self.env, **self.node_env}, temp_dir, self.workdir / f"{role}.log")
        if node.pid_ns_inode is None:
            raise RuntimeError(f"the {role} node did not start: {(self.workdir / f'{role}.log').read_text()[-2000:]}")
        self._inodes["pid"].add(node.pid_ns_inode)
        return node

    # --- using it ---------------------------------------------------------------------------------

    def run(self, argv: list[str], role: str | None = "head", env: dict | None = None, cwd: Path | None = None) -> Command:
        """Start ``argv`` in the namespace of ``role`` (None: on the host) with the cluster's environment."""
        on_line = self._monitor_line if argv[-2:] == ["--watch", ADDRESS] else None
        command = Command(argv, {**self.env, **(env or {})}, self.netns[role] if role else None, cwd, on_line)
        self.commands.append(command)
        return command

    def marl(self, *args: str, role: str | None = "head", env: dict | None = None) -> Command:
        return self.run([sys.executable, "-m", "marl.app.cli", *args], role=role, env=env)

    def _monitor_line(self, line: str) -> None:
        if line.startswith("{"):
            self.snapshots.append(json.loads(line))

    @staticmethod
    def _alive_ips(snapshot: dict) -> set[str]:
        return {n["ip"] for n in snapshot.get("nodes", []) if n["alive"]}

    def wait_for(self, predicate, timeout: float, what: str) -> dict:
        """The first monitor snapshot (from now on, or the latest) that satisfies ``predicate``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.snapshots and predicate(self.snapshots[-1]):
                return self.snapshots[-1]
            if self.monitor is not None and self.monitor.process.poll() is not None:
                code = self.monitor.process.returncode  # (a signal shows as minus its number)
                raise RuntimeError(f"{what}: the monitor ended with exit code {code}:\n{self.monitor.stderr[-2000:]}")
            time.sleep(0.1)
        raise TimeoutError(f"{what} within {timeout:.0f} s (logs in {self.workdir})")

    def node_ip(self, node_id: str) -> str | None:
        for snapshot in reversed(self.snapshots):
            for node in snapshot["nodes"]:
                if node["id"] == node_id:
                    return node["ip"]
        return None

    def runner_history(self) -> dict[str, list[dict]]:
        """Every env-runner actor seen, with each (state, node address, restarts) it went through and when."""
        history: dict[str, list[dict]] = {}
        for snapshot in self.snapshots:
            for runner in snapshot["runners"]:
                entry = {"t": snapshot["t"], "state": runner["state"], "node_ip": self.node_ip(runner["node"]), "restarts": runner["restarts"], "job": runner["job"]}
                past = history.setdefault(runner["id"], [])
                if not past or {k: past[-1][k] for k in ("state", "node_ip", "restarts")} != {k: entry[k] for k in ("state", "node_ip", "restarts")}:
                    past.append(entry)
        return history

    def node_death_time(self, ip: str) -> float | None:
        for snapshot in self.snapshots:
            if any(n["ip"] == ip and not n["alive"] for n in snapshot["nodes"]):
                return snapshot["t"]
        return None

    def sockets(self, role: str) -> dict[str, list[str]]:
        """The TCP sockets of a namespace: ``listening`` local addresses and ``connected`` peers."""
        def table(*flags):
            out = subprocess.run(["ip", "netns", "exec", self.netns[role], "ss", "-Hn", *flags], capture_output=True, text=True, timeout=30).stdout
            return [line.split() for line in out.splitlines() if line.strip()]

        listening = sorted({row[3] for row in table("-lt")})
        connected = sorted({row[4].rsplit(":", 1)[0] for row in table("-t") if len(row) > 4})
        return {"listening": listening, "connected_peers": connected}

    def interfaces(self, role: str) -> dict:
        """The namespace's addresses and routes (to show that no other network is reachable)."""
        addresses = [line.split()[3] for line in _ip("-n", self.netns[role], "-o", "-4", "addr").splitlines()]
        routes = [line.strip() for line in _ip("-n", self.netns[role], "route").splitlines() if line.strip()]
        return {"addresses": addresses, "routes": routes}

    def kill(self, role: str) -> float:
        """End every process of node ``role`` at once (its PID namespace); the time of the kill."""
        sent = self.nodes[role].kill()
        deadline = time.monotonic() + 20
        node_inode = self.nodes[role].pid_ns_inode
        while time.monotonic() < deadline and processes_in({"pid": {node_inode}}):
            time.sleep(0.05)
        return sent

    # --- tearing down -----------------------------------------------------------------------------

    def close(self, timeout: float = 60) -> dict:
        """End everything, delete the namespaces, verify; the report (raises if anything is left). The
        stop signals are held back meanwhile (delivered once it returns), so none cuts it short."""
        if self.closed is not None:
            return self.closed
        main = threading.current_thread() is threading.main_thread()
        held = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS) if main else None
        try:
            return self._close(timeout)
        finally:
            if held is not None:
                signal.pthread_sigmask(signal.SIG_SETMASK, held)

    def _gone(self) -> list[int]:
        """What is still alive of the cluster: processes in its namespaces or carrying its mark."""
        return sorted(set(processes_in(self._inodes)) | set(marked_processes(self.mark)))

    def _close(self, timeout: float) -> dict:
        t0 = time.monotonic()
        deadline = t0 + timeout
        for command in self.commands:
            command.kill()
        for node in self.nodes.values():
            node.kill()
        for name in self.netns.values():
            if name in _netns_names():
                _kill_netns(name, deadline)
        left = _kill_until_gone(self._gone, deadline)
        for command in self.commands:  # reap our own children (a zombie is not alive, but is not ended either)
            try:
                command.process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        namespaces_left = [n for n in _netns_names() if n in self.netns.values()]
        shutil.rmtree(self.workdir, ignore_errors=True)
        self.closed = {"seconds": round(time.monotonic() - t0, 2), "namespaces_left": namespaces_left, "processes_left": left}
        if namespaces_left or left:
            raise RuntimeError(f"teardown left namespaces {namespaces_left} and processes {left}")
        return self.closed


# --- the monitor (runs in the head's namespace) ---------------------------------------------------


def watch(address: str, interval: float = 0.25, timeout: float = 120) -> None:
    """Print Ray's node table and the env-runner actors as a JSON line whenever they change."""
    import logging

    host, port = address.rsplit(":", 1)
    deadline = time.monotonic() + timeout
    while True:
        try:
            socket.create_connection((host, int(port)), timeout=2).close()
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)
    import ray
    from ray._private import state

    ray.init(address=address, log_to_driver=False, logging_level=logging.ERROR)
    last = None
    while True:
        nodes = sorted(({"id": n["NodeID"], "ip": n["NodeManagerAddress"], "alive": bool(n["Alive"])} for n in ray.nodes()), key=lambda n: n["id"])
        runners = sorted(
            (
                {"id": actor_id, "state": actor["State"], "node": actor["Address"].get("NodeID"), "restarts": actor["NumRestarts"], "job": actor["JobID"]}
                for actor_id, actor in state.actors().items()
                if actor["ActorClassName"].endswith("EnvRunner")
            ),
            key=lambda r: r["id"],
        )
        snapshot = {"nodes": nodes, "runners": runners}
        if snapshot != last:
            print(json.dumps({"t": time.time(), **snapshot}), flush=True)
            last = snapshot
        time.sleep(interval)


if __name__ == "__main__" and sys.argv[1:2] == ["--watch"]:
    watch(sys.argv[2])
