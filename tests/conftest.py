"""Shared test set-up: headless always, and small helpers."""

import os

# Tests never open a window: should anything import pygame/SDL, it gets the dummy driver.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
