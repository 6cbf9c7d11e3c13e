"""A small compiled helper over Chipmunk: the loops that cost more in Python than in Chipmunk.

``chipmunk_helper.c`` holds a few loops over Chipmunk's own functions: set many bodies'
positions, step many spaces, read many bodies' states (:mod:`marl.batch_physics`), and count
the collisions an arena's agents begin (:mod:`marl.collisions`). Through pymunk each
of those is a Python call (and, for a collision, a Python callback) per body, per space or per
collision; here it is one foreign call for all of them.

The C file needs no Chipmunk header and links against nothing: :func:`_load` hands it
Chipmunk's functions as pointers read from pymunk's own compiled module, and every loop makes
exactly the calls pymunk would make, in the same order, so trajectories are the same to the
bit. It is compiled once per source and platform with the system's C compiler (``$CC``, else
``cc``, ``gcc`` or ``clang``) into the user's cache (``$MARL_CACHE``, else
``$XDG_CACHE_HOME/marl-arena``, else ``~/.cache/marl-arena``), written atomically, and loaded
through cffi's ABI mode. Where no compiler is found or the build fails (or ``MARL_NO_HELPER``
is set), :data:`helper` is None, :func:`why_unavailable` says why, and every caller keeps its
pymunk path, with the same numbers.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from cffi import FFI
from pymunk._chipmunk import ffi as pymunk_ffi
from pymunk._chipmunk import lib as _chipmunk

_SOURCE = Path(__file__).with_name("chipmunk_helper.c")

def _interface() -> str:
    """The helper's declarations, as the C file states them (between its ``cdef`` markers)."""
    text = _SOURCE.read_text()
    begin, end = text.index("/* cdef: begin"), text.index("/* cdef: end */")
    return text[text.index("*/", begin) + 2 : end]


#: The table of Chipmunk functions the helper calls, by its field and Chipmunk's name.
_FUNCTIONS = {
    "space_step": "cpSpaceStep",
    "set_position": "cpBodySetPosition",
    "get_position": "cpBodyGetPosition",
    "get_velocity": "cpBodyGetVelocity",
    "arbiter_shapes": "cpArbiterGetShapes",
    "shape_body": "cpShapeGetBody",
    "set_velocity": "cpBodySetVelocity",
    "get_angle": "cpBodyGetAngle",
}


def _cache_dir() -> Path:
    if os.environ.get("MARL_CACHE"):
        return Path(os.environ["MARL_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "marl-arena"


def _compile(target: Path) -> str | None:
    """Build ``target`` from the C source; the reason it failed, or None."""
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if compiler is None:
        return "no C compiler found (set CC, or install cc, gcc or clang)"
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target.parent) as work:
            built = Path(work) / target.name
            command = [*compiler.split(), "-O2", "-shared", "-fPIC", "-o", str(built), str(_SOURCE)]
            result = subprocess.run(command, capture_output=True, text=True, timeout=120)
            if result.returncode != 0:
                return f"{compiler} failed on {_SOURCE.name}: {result.stderr.strip()[:300]}"
            os.replace(built, target)  # atomic: another process sees the whole file or none
    except (OSError, subprocess.SubprocessError) as error:
        return f"could not build {target}: {error}"
    return None


def _load():
    ffi = FFI()
    ffi.cdef(_interface())
    if os.environ.get("MARL_NO_HELPER"):
        return ffi, None, "MARL_NO_HELPER is set"
    tag = hashlib.sha256(_SOURCE.read_bytes() + platform.platform().encode() + sys.version.encode()).hexdigest()[:16]
    target = _cache_dir() / f"chipmunk_helper-{tag}{'.dll' if sys.platform == 'win32' else '.so'}"
    if not target.exists():
        reason = _compile(target)
        if reason is not None:
            return ffi, None, reason
    try:
        lib = ffi.dlopen(str(target))
    except OSError as error:
        return ffi, None, f"could not load {target}: {error}"
    table = ffi.new("Chipmunk *")
    types = dict(ffi.typeof("Chipmunk").fields)
    for field, name in _FUNCTIONS.items():
        address = int(pymunk_ffi.cast("uintptr_t", pymunk_ffi.addressof(_chipmunk, name)))
        setattr(table, field, ffi.cast(types[field].type, address))
    lib.use_chipmunk(table)
    return ffi, lib, None


ffi, helper, _reason = _load()


def available() -> bool:
    """True when the helper is built and loaded."""
    return helper is not None


def why_unavailable() -> str | None:
    """Why the helper is not in use (None when it is)."""
    return _reason


def handle(pointer) -> int:
    """The address of one of pymunk's Chipmunk objects (``space._space``, ``body._body``) as an int."""
    return int(pymunk_ffi.cast("uintptr_t", pointer))


def address(cdata) -> int:
    """The address of one of the helper's own objects or functions, as an int."""
    return int(ffi.cast("uintptr_t", cdata))
