"""``render_mode="human"``: an env's RGB frames shown in a desktop window (pygame, as Gymnasium's envs do).

:func:`check_display` runs when an env is built with ``render_mode="human"``: where there is no
display to open a window on (Linux without ``$DISPLAY`` or ``$WAYLAND_DISPLAY``, and no
``$SDL_VIDEODRIVER`` chosen) or pygame is not installed, it raises a ``ValueError`` that names
``render_mode`` and says what to do instead, before anything else is built. :class:`Window`
opens lazily on the first frame and paces frames at the env's ``render_fps``; pygame is imported
only then, so the envs stay importable without it.
"""

from __future__ import annotations

import importlib.util
import os
import sys

import numpy as np

INSTALL = 'pip install -e ".[human]"'


def check_display() -> None:
    """A ValueError naming ``render_mode`` unless a window can be opened here."""
    if importlib.util.find_spec("pygame") is None:
        raise ValueError(f"render_mode: 'human' shows frames in a pygame window, and pygame is not installed ({INSTALL}); "
                         "render_mode='rgb_array' draws frames without it")
    if sys.platform.startswith("linux") and not any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")):
        raise ValueError("render_mode: 'human' needs a display to open a window on, and there is none ($DISPLAY and "
                         "$WAYLAND_DISPLAY are unset); use render_mode='rgb_array' (or `marl render`, which writes PNGs and a "
                         "GIF), or run under a virtual display such as `xvfb-run`")


class Window:
    """A pygame window showing RGB frames ``(H, W, 3)`` at most ``fps`` a second."""

    def __init__(self, title: str, fps: float):
        self.title, self.fps = title, float(fps)
        self._screen = self._clock = self._pygame = None

    def show(self, frame: np.ndarray) -> None:
        frame = np.ascontiguousarray(frame)
        if self._screen is None or self._screen.get_size() != (frame.shape[1], frame.shape[0]):
            self._open(frame.shape[1], frame.shape[0])
        pygame = self._pygame
        pygame.event.pump()  # keep the window responsive (and closable) between frames
        self._screen.blit(pygame.surfarray.make_surface(frame.swapaxes(0, 1)), (0, 0))
        pygame.display.flip()
        self._clock.tick(self.fps)

    def _open(self, width: int, height: int) -> None:
        import pygame

        self._pygame = pygame
        try:
            pygame.display.init()
            self._screen = pygame.display.set_mode((width, height))
        except pygame.error as error:
            raise RuntimeError(f"render_mode: 'human' could not open a window ({error}); use render_mode='rgb_array'") from None
        pygame.display.set_caption(self.title)
        self._clock = pygame.time.Clock()

    @property
    def is_open(self) -> bool:
        return self._screen is not None

    def close(self) -> None:
        if self._screen is not None:
            self._pygame.display.quit()
            self._screen = None
