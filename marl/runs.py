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
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from marl.files import read_json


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
        return read_json(self.run_json, "run")

    def read_progress(self) -> dict:
        return read_json(self.checkpoint_progress, "checkpoint")
