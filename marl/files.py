"""Writing files so that nothing a user saved is ever lost or half-written.

Every file marl-arena writes (frames, GIFs, checkpoints, policies, metrics,
pictures) goes through :func:`write_atomic`: the content is written to a
temporary file in the target's folder and renamed over the target, which
POSIX makes atomic. A crash or Ctrl-C leaves either the old file or the new
one, never a torn mix, and no temporary file behind.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any


def _atomic_target(path: Path) -> Path:
    """A temporary file beside ``path`` (same filesystem, so the final rename is atomic)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file ordinary permissions
    return Path(tmp)


def write_atomic(path: str | os.PathLike, write) -> Path:
    """Call ``write(tmp_path)`` then rename the result onto ``path``; clean up on failure."""
    path = Path(path)
    tmp = _atomic_target(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path``, atomically."""
    return write_atomic(path, lambda tmp: Path(tmp).write_text(text))


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as indented JSON, atomically."""
    return write_text(path, json.dumps(data, indent=2, default=_json_default) + "\n")


def _json_default(value):
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def check_folder_path(path: str | os.PathLike, flag: str) -> Path:
    """``path`` as a folder to write into: a ValueError naming ``flag`` if it is a file or lies under one."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag}: {str(path)!r} is a file, not a folder")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"{flag}: {str(path)!r} lies under {str(parent)!r}, which is a file, not a folder")
            break
    return path


def read_text(path: str | os.PathLike, what: str) -> str:
    """The UTF-8 text of a file every reader of specs, plans and JSON shares: a ValueError naming
    ``what`` and the file when it cannot be read or is not UTF-8 (never the codec's message alone)."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(f"{what}: {str(path)!r} is not UTF-8 text (byte {error.start} is {error.object[error.start:error.start + 1]!r})") from None
    except OSError as error:
        raise ValueError(f"{what}: cannot read {str(path)!r} ({error.strerror or error})") from None


def read_json(path: Path, what: str) -> dict:
    """Read a JSON file; a clear ValueError when it is missing or damaged."""
    if not path.is_file():
        raise ValueError(f"{what}: no file at {str(path)!r}")
    text = read_text(path, what)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{what}: {str(path)!r} is not valid JSON ({error})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{what}: {str(path)!r} does not hold a JSON object")
    return data
