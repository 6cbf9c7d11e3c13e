"""``marl render`` end to end, by subprocess, as a user runs it."""

import subprocess
import sys

from PIL import Image


def marl(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "marl.app.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def test_render_warehouse_writes_numbered_pngs_and_a_gif(tmp_path):
    out = tmp_path / "frames"
    result = marl("render", "warehouse", "--layout", "garment", "--robots", "4", "--steps", "12", "--out", str(out), "--no-mp4")
    assert result.returncode == 0, result.stderr
    pngs = sorted(out.glob("frame_*.png"))
    assert [p.name for p in pngs[:2]] == ["frame_0000.png", "frame_0001.png"]
    assert len(pngs) == 13  # the reset state and one frame per step
    with Image.open(out / "episode.gif") as gif:
        assert gif.n_frames == 13
    assert "wrote 13 PNG frames" in result.stdout


def test_render_accepts_a_floor_plan_file(tmp_path):
    plan = tmp_path / "plan.txt"
    plan.write_text("C...M\n.R.R.\n")
    result = marl("render", "warehouse", "--layout", str(plan), "--robots", "2", "--steps", "3", "--out", str(tmp_path / "o"), "--no-mp4")
    assert result.returncode == 0, result.stderr
    assert len(list((tmp_path / "o").glob("frame_*.png"))) == 4


def test_bad_arguments_give_one_clear_line_not_a_traceback(tmp_path):
    result = marl("render", "warehouse", "--layout", "nowhere", "--steps", "3", "--out", str(tmp_path))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "marl render: error: --layout: unknown layout 'nowhere'" in result.stderr
    result = marl("render", "warehouse", "--robots", "0", "--out", str(tmp_path))
    assert result.returncode == 2 and "--robots: must lie in [1," in result.stderr


def test_render_accepts_a_one_row_floor_plan_file(tmp_path):
    plan = tmp_path / "row.txt"
    plan.write_text("C.R.M\n")
    result = marl("render", "warehouse", "--layout", str(plan), "--robots", "1", "--steps", "2", "--out", str(tmp_path / "o"), "--no-mp4")
    assert result.returncode == 0, result.stderr


def test_a_shorter_render_removes_the_stale_frames_of_a_longer_one(tmp_path):
    out = tmp_path / "f"
    assert marl("render", "warehouse", "--steps", "6", "--out", str(out), "--no-mp4").returncode == 0
    assert marl("render", "warehouse", "--steps", "2", "--out", str(out), "--no-mp4").returncode == 0
    assert sorted(p.name for p in out.glob("frame_*.png")) == ["frame_0000.png", "frame_0001.png", "frame_0002.png"]


def test_bad_render_options_fail_before_simulating(tmp_path):
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("x")
    for args, message in (
        (["--fps", "0"], "--fps: must be a frame rate in (0, 100]"),
        (["--fps", "nan"], "--fps: must be a frame rate in (0, 100]"),
        (["--seed", "-1"], "--seed: must be an integer >= 0"),
        (["--out", str(not_a_folder)], "is a file, not a folder"),
    ):
        result = marl("render", "warehouse", "--steps", "2", *args)
        assert result.returncode == 2 and message in result.stderr, (args, result.stderr)
        assert "Traceback" not in result.stderr
