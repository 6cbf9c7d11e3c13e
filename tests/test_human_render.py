"""``render_mode="human"``: a real window where there is a display, a clear error where there is none (issue 32).

PettingZoo's ``render_test`` builds every env with ``render_mode="human"`` and then each of its
``render_modes``; here it runs on every version under Xvfb (a virtual X display), and the window's
pixels are read back to check it shows the env's frame. Where Xvfb cannot be installed the
display tests skip, saying so; the no-display error is checked everywhere.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from envs import registry

ROOT = Path(__file__).resolve().parents[1]
VERSIONS = sorted({entry.module for entry in registry.ENVS.values()})
NO_DISPLAY = ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the no-display test reads Linux's $DISPLAY")
@pytest.mark.parametrize("version", VERSIONS)
def test_without_a_display_human_mode_is_refused_naming_render_mode(version, monkeypatch):
    pytest.importorskip("pygame")
    for name in NO_DISPLAY:
        monkeypatch.delenv(name, raising=False)
    module = next(e for e in registry.ENVS.values() if e.module == version).load()
    with pytest.raises(ValueError, match=r"render_mode: 'human' needs a display to open a window on, and there is none"):
        module.parallel_env(render_mode="human")
    with pytest.raises(ValueError, match=r"render_mode: 'human' needs a display"):
        module.env(render_mode="human")


@pytest.fixture(scope="module")
def xvfb():
    """The display number of a running Xvfb, for this file's tests."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (Debian: apt-get install xvfb; .ci/run installs it where it can)")
    pytest.importorskip("pygame")
    read, write = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                              pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as pipe:
        number = pipe.readline().strip()
    if not number:
        server.kill()
        pytest.skip("Xvfb did not start")
    yield f":{number}"
    server.terminate()
    server.wait(timeout=10)


SCRIPT = """
import numpy as np, pygame
from pettingzoo.test import render_test
import {module} as m
render_test(lambda render_mode=None: m.env(render_mode=render_mode, max_cycles=10))
env = m.parallel_env(render_mode="human", max_cycles=10)
env.reset(seed=0)
env.step({{a: env.action_space(a).sample() for a in env.agents}})  # a window shows the step
shown = pygame.surfarray.array3d(pygame.display.get_surface()).swapaxes(0, 1)
assert env.render() is None
assert shown.shape == env._draw().shape and np.array_equal(shown, env._draw()), "the window does not show the frame"
assert pygame.display.get_caption()[0] == env.metadata["name"]
env.close()
assert not pygame.display.get_init()
print("ok", shown.shape)
"""


@pytest.mark.parametrize("version", VERSIONS)
def test_pettingzoo_render_test_passes_and_the_window_shows_the_frame(version, xvfb):
    env = {**os.environ, "DISPLAY": xvfb, "PYTHONPATH": str(ROOT), "PYGAME_HIDE_SUPPORT_PROMPT": "1"}
    env.pop("SDL_VIDEODRIVER", None)
    result = subprocess.run([sys.executable, "-c", SCRIPT.format(module=version)], env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.startswith("ok (")
