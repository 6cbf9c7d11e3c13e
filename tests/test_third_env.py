"""Adding an env is one registry entry: a small third env, defined here on the shared arena, trains,
evaluates and renders through the ``marl`` command without any other file changing.

``beacon_v0``: walkers on a floor plan step between cells (the warehouse's grid moves,
executed by the physics) and are rewarded for standing close to the plan's ``M`` cell.
This module is the env, its config, its report, and its registry entry at once.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest
from gymnasium import spaces

from envs import registry
from envs.base import ArenaEnv, ObservationLayout
from marl import floorplan
from marl import render as rendering
from marl.app import cli, options
from marl.arena import AgentSpec, Arena
from marl.evaluate import markdown_table
from marl.motion import OFFSET_XY


@dataclass(frozen=True)
class BeaconConfig:
    """layout: a floor plan with one ``M`` cell (the beacon); n_walkers; max_cycles; render_mode."""

    layout: str = "tiny"
    n_walkers: int = 2
    max_cycles: int = 20
    render_mode: str | None = None


class BeaconEnv(ArenaEnv):
    metadata = {"name": "beacon_v0", "render_modes": ["rgb_array"], "render_fps": 8, "is_parallelizable": True}

    def __init__(self, **kwargs):
        self.config = self._build_config(BeaconConfig, kwargs)
        self.render_mode = self.config.render_mode
        self.plan = floorplan.load(self.config.layout, {"tiny": "C..M\n.#..\nR..."}, extra_chars="CMR")
        self._beacon = np.array(floorplan.cell_centre(self.plan.cells("M")[0]))
        self._set_agents([f"walker_{i}" for i in range(self.config.n_walkers)])
        self.observation_layout = ObservationLayout.of(("position", 2), ("to_beacon", 2))
        self._observation_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
        self._action_space = spaces.Discrete(5)

    def reset(self, seed=None, options=None):
        self._seed_rng(seed)
        cells = [self.plan.free_cells[i] for i in self._rng.permutation(len(self.plan.free_cells))[: self.config.n_walkers]]
        self.arena = Arena(self.plan, dt=0.03)
        for cell in cells:
            self.arena.add_agent(floorplan.cell_centre(cell), AgentSpec())
        self._step_count = 0
        self.agents = list(self.possible_agents)
        return self._observe(), self._infos()

    def _parse_actions(self, actions):
        self._check_action_dict(actions)
        return np.array([int(actions[a]) for a in self.possible_agents])

    def _advance(self, commands):
        cells = np.floor(self.arena.positions()) + 0.5
        self.arena.drive_to(cells + OFFSET_XY[commands])
        self.arena.step(16)
        self._step_count += 1
        return -self._distances()

    def _distances(self):
        return np.hypot(*(self.arena.positions() - self._beacon).T)

    def _observe_array(self, out=None):
        pos = self.arena.positions()
        size = np.array([self.plan.width, self.plan.height])
        obs = np.clip(np.hstack([pos / size, (self._beacon - pos) / size]), -1, 1).astype(np.float32)
        if out is not None:
            out[:] = obs
        return obs

    def _infos(self):
        return {a: {"distance": float(d)} for a, d in zip(self.possible_agents, self._distances())}

    def _draw(self):
        pos = self.arena.positions()
        return rendering.draw_agents(rendering.draw_floor(self.plan), pos, self.arena.radii, np.zeros(len(pos), bool), [])


def parallel_env(**kwargs):
    return BeaconEnv(**kwargs)


# --- the report -------------------------------------------------------------------------------

HEADLINE = ("distance", "mean distance to the beacon")


def headline(final_infos):
    return float(np.mean([info["distance"] for info in final_infos]))


def matchups(trained, trained_name, random, env):
    return {trained_name: trained, "random": random}


def summarise(records):
    return {"distance": float(np.mean([headline(list(r["final_infos"].values())) for r in records]))}


def references(env_kwargs):
    return {}


def table(rows, references):
    return markdown_table(["policy", "final distance (m)"], [[name, row["distance"]] for name, row in rows.items()])


def curve_references(evaluation):
    return {"distance: random": evaluation["rows"]["random"]["distance"]}


# --- the one entry ----------------------------------------------------------------------------


@pytest.fixture
def beacon_registered():
    entry = registry.register(registry.EnvEntry(
        name="beacon", module=__name__, config=f"{__name__}:BeaconConfig", report=__name__,
        options=(registry.LAYOUT, registry.Option("--walkers", "n_walkers", "walkers"), registry.MAX_CYCLES),
    ))  # fmt: skip
    yield entry
    registry.ENVS.pop("beacon")


def test_a_third_env_trains_evaluates_and_renders_through_one_registry_entry(beacon_registered, tmp_path, capsys):
    run = tmp_path / "run"
    args = ["train", "beacon", "--algo", "ppo", "--steps", "2048", "--walkers", "2", "--max-cycles", "16",
            "--out", str(run), "--eval-episodes", "2", "--gif-steps", "4", "--no-progress"]  # fmt: skip
    assert cli.main(args) == 0
    for name in ("run.json", "policy.zip", "metrics.json", "learning_curve.png", "evaluation.md", "episode.gif"):
        assert (run / name).is_file(), name
    spec = json.loads((run / "run.json").read_text())["spec"]
    assert spec["env"] == "beacon" and spec["env_kwargs"] == {"layout": "tiny", "n_walkers": 2, "max_cycles": 16}
    metrics = json.loads((run / "metrics.json").read_text())
    assert set(metrics["evaluation"]["rows"]) == {"trained (ppo)", "random"}
    assert metrics["curve"] and all("distance" in record for record in metrics["curve"])
    capsys.readouterr()

    assert cli.main(["eval", str(run), "--episodes", "2", "--json"]) == 0
    evaluation = json.loads(capsys.readouterr().out)
    assert evaluation["rows"]["random"]["distance"] > 0

    frames = tmp_path / "frames"
    assert cli.main(["render", "beacon", "--steps", "3", "--out", str(frames), "--no-mp4", "--policy", str(run)]) == 0
    assert len(list(frames.glob("frame_*.png"))) == 4 and (frames / "episode.gif").is_file()


def test_the_entry_reads_its_defaults_from_the_config(beacon_registered):
    parser = cli.build_parser()
    args = parser.parse_args(["train", "beacon"])
    assert options.env_kwargs(beacon_registered, args) == {"layout": "tiny", "n_walkers": 2, "max_cycles": 20}
    args = parser.parse_args(["render", "beacon", "--walkers", "3", "--layout", "garment"])
    assert options.env_kwargs(beacon_registered, args) == {"layout": "garment", "n_walkers": 3, "max_cycles": 20}
