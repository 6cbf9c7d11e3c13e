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


def parallel_env(**kwargs):
    """The warehouse's parallel env, in a module without a ``vector_env``: the registry entry below has none."""
    from envs import warehouse_v0

    return warehouse_v0.parallel_env(**kwargs)


@pytest.fixture
def without_vector_env():
    """An env registered with the warehouse's config but only a parallel env (this module's), no vector env."""
    from envs import registry

    warehouse = registry.get("warehouse")
    entry = registry.register(registry.EnvEntry(name="warehouse_parallel_only", module=__name__, config=warehouse.config,
                                                report=warehouse.report))  # fmt: skip
    assert not entry.has_vector_env
    yield entry.name
    registry.ENVS.pop(entry.name)
