"""Progress in a log is whole lines, a few per run; on a terminal it stays tqdm's live bar (issue 32)."""

from __future__ import annotations

import io
import subprocess
import sys

import pytest

from marl.progress import LineBar, tqdm


class Terminal(io.StringIO):
    """A text stream that says it is a terminal, as a console's stderr does."""

    def isatty(self) -> bool:
        return True


def test_a_log_gets_a_line_every_five_percent_and_no_carriage_return():
    log = io.StringIO()
    bar = tqdm(total=10_000, desc="train ppo on warehouse", unit="agent-step", file=log)
    assert isinstance(bar, LineBar)
    for _ in range(1000):
        bar.update(10)
        bar.set_postfix(ret=1.0)
    bar.close()
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue()
    assert len(lines) == 21  # 0%, 5%, ..., 100%
    assert lines[0].startswith("train ppo on warehouse:   0% | 0/10000") and lines[-1].startswith("train ppo on warehouse: 100% | 10000/10000")


def test_an_interrupted_bar_ends_with_its_count_and_an_iterable_without_a_length_is_timed():
    log = io.StringIO()
    bar = tqdm(total=1000, initial=100, desc="resumed", file=log)
    bar.update(333)
    bar.close()
    assert log.getvalue().splitlines()[-1].startswith("resumed:  43% | 433/1000")
    log = io.StringIO()
    assert list(tqdm(iter(range(50)), desc="stream", file=log)) == list(range(50))
    assert [line.split(" [")[0] for line in log.getvalue().splitlines()] == ["stream: 0", "stream: 50"]


def test_a_terminal_keeps_tqdms_live_bar_and_bad_steps_are_refused():
    screen = Terminal()
    bar = tqdm(total=10, desc="live", file=screen)
    assert not isinstance(bar, LineBar)
    bar.update(10)
    bar.close()
    assert "\r" in screen.getvalue()
    with pytest.raises(ValueError, match=r"every_percent: must lie in \(0, 100\], got 0"):
        tqdm(total=10, file=io.StringIO(), every_percent=0)


def test_marl_writes_lines_not_carriage_returns_when_stderr_is_a_file(tmp_path):
    result = subprocess.run([sys.executable, "-m", "marl.app.cli", "render", "warehouse", "--layout", "tiny", "--robots", "1",
                             "--steps", "40", "--out", str(tmp_path / "frames")], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    progress = [line for line in result.stderr.splitlines() if line.startswith("simulating")]
    assert "\r" not in result.stderr and 2 <= len(progress) <= 21, result.stderr
