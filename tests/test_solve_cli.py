"""``marl solve`` end to end, by subprocess: tables, JSON, pictures, the warehouse, clean errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from PIL import Image


def marl(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "marl.app.cli", "solve", *args], capture_output=True, text=True, timeout=120, cwd=cwd)


def test_shipped_world_prints_values_and_arrows():
    out = marl("classic")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert "   0.812    0.868    0.918    1.000" in lines
    assert "   0.762    #####    0.660   -1.000" in lines
    policy = lines[lines.index("policy:") + 1 :][:3]
    assert policy in (["→ → → +", "↑ # ↑ -", "↑ ← ← ←"], ["> > > +", "^ # ^ -", "^ < < <"])


def test_json_output_and_methods_agree():
    vi = marl("classic", "--json")
    pi = marl("classic", "--json", "--method", "pi")
    assert vi.returncode == pi.returncode == 0, vi.stderr + pi.stderr
    a, b = json.loads(vi.stdout), json.loads(pi.stdout)
    assert a["method"] == "vi" and b["method"] == "pi"
    assert isinstance(a["iterations"], int) and a["iterations"] > 1
    assert a["values"][1][1] is None and a["policy"][1][1] is None  # the wall
    assert a["values"][0][3] == 1.0 and a["values"][1][3] == -1.0  # terminals: their own value
    assert a["policy"][0][3] is None and a["policy"][0][0] == "east"
    for row_a, row_b in zip(a["values"], b["values"]):
        for x, y in zip(row_a, row_b):
            assert (x is None and y is None) or abs(x - y) <= 1e-8
    assert a["policy"] == b["policy"]
    # Q-values: {action: Q} per cell; the best action's Q is the cell's value, the policy takes it
    q = a["q"][0][0]
    assert set(q) == {"north", "south", "west", "east"} and a["q"][1][1] is None and a["q"][0][3] is None
    assert max(q.values()) == pytest.approx(a["values"][0][0], abs=1e-9) and max(q, key=q.get) == a["policy"][0][0]


def test_spec_file_and_plot(tmp_path):
    spec = tmp_path / "corridor.toml"
    spec.write_text('layout = ["...+"]\nliving_reward = -1.0\ngamma = 1.0\nslip = 0.0\n[terminals]\n"+" = 0.0\n')
    picture = tmp_path / "out" / "corridor.png"
    out = marl(str(spec), "--json", "--plot", str(picture))
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["values"] == [[-3.0, -2.0, -1.0, 0.0]]  # deterministic corridor: minus the steps to the exit
    assert data["policy"] == [["east", "east", "east", None]]
    with Image.open(picture) as image:
        assert image.format == "PNG" and image.width > 100 and image.height > 50


def test_warehouse_prints_the_delivery_cycle_and_writes_the_map(tmp_path):
    out = marl("warehouse", "--layout", "garment", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "optimal expected delivery cycle:" in out.stdout
    assert "average-reward optimum (relative value iteration on the delivery rate): best expected cycle 48.748 steps" in out.stdout
    assert "the discounted policy above: 48.895 steps" in out.stdout
    # Not into the current folder (a repo root, often) but under the git-ignored runs/.
    assert (tmp_path / "runs" / "solve" / "warehouse_garment_values.png").is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["runs"]
    assert "value map written to runs/solve/warehouse_garment_values.png" in out.stdout
    picture = tmp_path / "maps" / "garment.png"
    out = marl("warehouse", "--layout", "garment", "--plot", str(picture), cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert picture.is_file() and f"value map written to {picture}" in out.stdout


def test_warehouse_json(tmp_path):
    out = marl("warehouse", "--layout", "tiny", "--slip", "0", "--gamma", "0.95", "--json", "--plot", str(tmp_path / "tiny.png"))
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["cycle_steps"] == pytest.approx(6.0) and data["first_delivery_steps"] == pytest.approx(5.0)
    assert data["values"]["empty"][1][1] is None and data["start"] == [2, 0]
    assert data["average_reward"]["best_cycle_steps"] == pytest.approx(6.0)  # deterministic: the discounted optimum is the best cycle
    assert data["q"]["empty"][1][1] is None and set(data["q"]["loaded"][2][0]) == {"stay", "north", "south", "west", "east"}
    assert (tmp_path / "tiny.png").is_file()


@pytest.mark.parametrize(
    "args, message",
    [
        (["nowhere"], "unknown world 'nowhere'"),
        (["classic", "--layout", "tiny"], "--layout: only for 'marl solve warehouse'"),
        (["classic", "--plot", "map.jpg"], "give a path ending in .png"),
        (["warehouse", "--gamma", "1"], r"gamma must lie in [0, 1)"),
        (["warehouse", "--layout", "nope"], "unknown layout 'nope'"),
    ],
)
def test_errors_are_one_clean_line(args, message, tmp_path):
    out = marl(*args, cwd=tmp_path)
    assert out.returncode == 2
    assert message in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_bad_spec_file(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text('layout = ["..X+"]\nliving_reward = -1.0\ngamma = 0.9\n[terminals]\n"+" = 1.0\n')
    out = marl(str(spec))
    assert out.returncode == 2 and "unknown cell character 'X'" in out.stderr


def test_a_spec_file_that_is_not_utf8_is_named(tmp_path):
    spec = tmp_path / "latin1.toml"
    data = 'layout = ["...+"]\n# caf\u00e9\nliving_reward = -0.04\ngamma = 0.9\n[terminals]\n"+" = 1.0\n'.encode("latin-1")
    spec.write_bytes(data)
    out = marl(str(spec))
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip() == f"marl solve: error: grid world: {str(spec)!r} is not UTF-8 text (byte {data.index(0xE9)} is b'\\xe9')"
