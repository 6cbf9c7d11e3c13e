"""The second design's run-folder writer that reads how the trained hiders leave the door
(``benchmarks/experiments/emergence_v2.py``'s ``preparation_end``), on the committed run's policy."""

import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.experiments import emergence_v2  # noqa: E402

COMMITTED = ROOT / "benchmarks" / "results" / "emergence_v2"


def test_preparation_end_reads_the_ladders_rung_the_rung_below_and_the_default_game(tmp_path):
    out, work = tmp_path / "out", tmp_path / "work"
    out.mkdir()
    work.mkdir()
    shutil.copy(COMMITTED / "policy.zip", out / "policy.zip")
    ladder = json.loads((COMMITTED / "ladder.json").read_text())
    ladder["position"] = 1
    (work / "progress.json").write_text(json.dumps({"ladder": ladder}))

    table = emergence_v2.preparation_end(out, work, episodes=2)

    assert list(table) == [ladder["rungs"][0][0], ladder["rungs"][1][0], "default game"]
    for row in table.values():
        assert row["episodes"] == 2
        assert all(0.0 <= row[key] <= 1.0 for key in ("covered", "fort", "hidden"))
        assert row["fort"] <= row["covered"]  # a fort is a door covered by hider-locked planks
        assert row["plank_to_pose"] >= 0.0
        split = [v for v in (row["hidden_if_covered"], row["hidden_if_not"]) if v is not None]
        assert min(split) <= row["hidden"] <= max(split)  # the mean lies between its two parts
    assert json.loads((out / "preparation_end.json").read_text()) == table
    assert (out / "preparation_end.md").read_text().count("\n| ") == 4  # the header's rule and a row per start


def test_preparation_end_adds_no_second_default_game_when_the_ladder_ends_there(tmp_path, monkeypatch):
    out, work = tmp_path / "out", tmp_path / "work"
    out.mkdir()
    work.mkdir()
    shutil.copy(COMMITTED / "policy.zip", out / "policy.zip")
    ladder = json.loads((COMMITTED / "ladder.json").read_text())
    ladder["position"] = len(ladder["rungs"]) - 1  # the last rung: the default game itself
    (work / "progress.json").write_text(json.dumps({"ladder": ladder}))
    starts = []  # every episode's reset options: one episode per start, none played twice
    make = emergence_v2.env_fn

    def counting_env_fn(**extra):
        env = make(**extra)
        reset = env.reset

        def counted(*args, **kwargs):
            starts.append(dict(kwargs.get("options") or {}))
            return reset(*args, **kwargs)

        env.reset = counted
        return env

    monkeypatch.setattr(emergence_v2, "env_fn", counting_env_fn)
    table = emergence_v2.preparation_end(out, work, episodes=1)
    assert list(table) == [ladder["rungs"][-2][0], ladder["rungs"][-1][0]]
    assert len(starts) == 2


def test_the_rungs_check_plays_the_ladder_it_is_given_from_each_rungs_start(tmp_path):
    from policies.hide_and_seek.ladder import Rung

    near = Rung("planks near the door, hiders anywhere", (("box_at_door_probability", 1.0), ("box_door_distance", 1.5)))
    rungs = (near, Rung("default game", ()))

    table = emergence_v2.rung_table(1, rungs=rungs)

    cells = {(r["name"], r["hiders"], r["seekers"]) for r in table["rows"]}
    assert cells == {(rung.name, h, s) for rung in rungs for h in ("fort-building", "hiding", "random")
                     for s in ("raiding", "raiding-around-boxes")}  # fmt: skip
    assert all(r["episodes"] == 1 and 0.0 <= r["hidden_fraction"] <= 1.0 for r in table["rows"])
    markdown = emergence_v2.rung_markdown(table)
    assert markdown.count(f"| 0. {near.name} |") == 3 and markdown.count("| 1. default game |") == 3

    path = emergence_v2.rung_frames(tmp_path / "rungs.png", rungs=rungs[:1])  # one rung: one panel
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
