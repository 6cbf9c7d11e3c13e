"""Shared test set-up: headless always, and small helpers."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

# Tests never open a window: should anything import pygame/SDL, it gets the dummy driver.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def plays_the_same_without_numba():
    """``check(script)``: run ``script`` in two fresh interpreters, once with numba unimportable
    (so the envs fall back to their numpy twins) and once with it, and assert that both succeed
    and print the same. In the script, ``assert not env.use_compiled`` is what holds without
    numba; with numba it is run as ``assert env.use_compiled``."""
    root = Path(__file__).resolve().parents[1]
    hide_numba = "import sys; sys.modules['numba'] = None  # any 'import numba' now raises ImportError\n"

    def check(script: str) -> None:
        def run(code: str):
            return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root, timeout=120)

        fallback = run(hide_numba + script)
        assert fallback.returncode == 0, fallback.stderr
        compiled = run(script.replace("assert not", "assert"))
        assert compiled.returncode == 0, compiled.stderr
        assert fallback.stdout == compiled.stdout

    return check

