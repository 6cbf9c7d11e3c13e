"""The layout of a training run folder, and reading/writing its files atomically.

``marl train`` writes, and ``marl eval`` / ``marl render --policy`` read::

    runs/NAME/
      run.json            what was trained: env, env options, algo, hyper-parameters, seed, budget
      checkpoint/         the latest checkpoint: policy.zip + progress.json (curve so far)
      policy.zip          the final policy
      metrics.json        learning curve, evaluation, timings
      learning_curve.png  return and deliveries (or hidden fraction) over agent-steps
      evaluation.md       the evaluation table
      episode.gif         the trained agents, one episode
      traffic.png         warehouse: cell occupancy and collisions per cell, per evaluated policy
      tb/                 TensorBoard logs
      .lock               while a ``marl train`` writes the folder (see :func:`locked`)
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from marl.files import read_json

try:
    import fcntl
except ImportError:  # not POSIX: runs are not locked
    fcntl = None

#: The lock file a training run holds in its folder.
LOCK_NAME = ".lock"


@dataclass(frozen=True)
class RunDir:
    """Paths of one run folder."""

    root: Path

    @property
    def run_json(self) -> Path:
        return self.root / "run.json"

    @property
    def checkpoint_dir(self) -> Path:
        return self.root / "checkpoint"

    @property
    def checkpoint_policy(self) -> Path:
        return self.checkpoint_dir / "policy.zip"

    @property
    def checkpoint_progress(self) -> Path:
        return self.checkpoint_dir / "progress.json"

    @property
    def policy(self) -> Path:
        return self.root / "policy.zip"

    @property
    def metrics(self) -> Path:
        return self.root / "metrics.json"

    @property
    def curve_png(self) -> Path:
        return self.root / "learning_curve.png"

    @property
    def evaluation_md(self) -> Path:
        return self.root / "evaluation.md"

    @property
    def gif(self) -> Path:
        return self.root / "episode.gif"

    @property
    def traffic_png(self) -> Path:
        return self.root / "traffic.png"

    @property
    def tensorboard(self) -> Path:
        return self.root / "tb"

    def read_run(self) -> dict:
        if not self.root.is_dir():
            raise ValueError(f"run: no run folder at {str(self.root)!r}")
        if not self.run_json.exists():
            inside = sorted(str(p.parent) for p in self.root.glob("*/run.json"))
            hint = f"; the run folders in it are {inside}" if inside else "; give a folder that marl train wrote, such as runs/NAME"
            raise ValueError(f"run: {str(self.root)!r} is not a run folder (it holds no run.json){hint}")
        return read_json(self.run_json, "run")

    def read_progress(self) -> dict:
        return read_json(self.checkpoint_progress, "checkpoint")


@contextmanager
def locked(folder: Path, flag: str = "out"):
    """Hold the run folder ``folder`` (made if missing) for one writer: a second one gets a
    ValueError naming ``flag`` and the holder's pid.

    The lock is an ``fcntl.flock`` on ``folder/.lock``, which the kernel releases when its
    process dies however it dies, so a lock file left by a killed run never blocks. The
    holder removes the file on the way out, while still holding it; a writer that opened
    the old file meanwhile notices (the path no longer leads to what it locked) and tries
    again on the new one.
    """
    folder.mkdir(parents=True, exist_ok=True)
    if fcntl is None:
        yield
        return
    path = folder / LOCK_NAME
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise ValueError(
                f"{flag}: {str(folder)!r} is in use by another marl train (pid {holder}); "
                f"wait for it to finish or choose another {flag}"
            ) from None
        try:
            current = os.stat(path)
        except FileNotFoundError:
            current = None
        if current is not None and os.path.samestat(os.fstat(fd), current):
            break
        os.close(fd)  # the holder we raced removed this file: lock the one at the path now
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    try:
        yield
    finally:
        path.unlink(missing_ok=True)
        os.close(fd)
