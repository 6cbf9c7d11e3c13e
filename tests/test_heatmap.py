"""marl.heatmap: per-cell traffic counts from step infos add up to the fleet's figures; the PNG is written."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from envs import warehouse_v0
from envs.warehouse import report
from marl import evaluate as ev
from marl.heatmap import TrafficRecorder, save_traffic_map
from policies.warehouse.planner import ValueIterationPolicy
from policies.random_policy import RandomPolicy


def make_env():
    return warehouse_v0.parallel_env(layout="garment", n_robots=6, max_cycles=120)


def test_maps_add_up_to_the_evaluation_figures(tmp_path):
    recorders, summaries = {}, {}
    for name, policy in (("random", lambda env: RandomPolicy(env, seed=0)), ("value iteration", ValueIterationPolicy)):
        recorder = TrafficRecorder(make_env().plan)
        summaries[name] = report.summarise(ev.run_episodes(policy, make_env, 2, seed=0, recorder=recorder))
        recorders[name] = recorder
        assert recorder.steps == 240
        occupancy = recorder.occupancy_percent()
        assert np.isnan(occupancy[make_env().plan.walls]).all()
        assert np.nansum(occupancy) == pytest.approx(6 * 100.0)  # six robots, each somewhere every step
        collisions = recorder.collisions_per_1000_steps()
        assert np.nansum(collisions) == pytest.approx(summaries[name]["collisions_per_1000_steps"])
        assert np.nansum(collisions) > 0
    # The congestion-blind planner keeps to its shortest paths; random play spreads over the floor.
    assert (recorders["value iteration"].occupancy > 0).sum() < (recorders["random"].occupancy > 0).sum()
    path = save_traffic_map(tmp_path / "traffic.png", recorders)
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.width > 2 * 20 * 40 and image.height > 2 * 9 * 40  # two columns, two rows of 20 x 9 maps
    summary = recorders["random"].summary()
    assert summary["steps"] == 240 and len(summary["occupancy_percent"]) == 9


def test_bad_input_is_refused(tmp_path):
    recorder = TrafficRecorder(make_env().plan)
    with pytest.raises(ValueError, match="infos: the traffic map needs 'cell_row', 'cell_col' and 'collisions'"):
        recorder.record({"robot_0": {"deliveries": 1}})
    with pytest.raises(ValueError, match="path: the traffic map is a PNG"):
        save_traffic_map(tmp_path / "traffic.jpg", {"x": recorder})
    with pytest.raises(ValueError, match="recorders: need at least one"):
        save_traffic_map(tmp_path / "traffic.png", {})
