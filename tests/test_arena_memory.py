"""Resets do not leak native memory: every arena shares pymunk batch buffers (pymunk never frees one).

Before, each reset's new Arena made a ``pymunk.batch.Buffer`` whose C arrays were never
freed (about 3.4 KB a reset of ``large`` with 32 robots, +6 MiB over 2,000 resets). The
C heap is measured with glibc's ``mallinfo2`` (bytes malloc has handed out and not had
back), which sees native allocations that tracemalloc does not.
"""

import ctypes
import ctypes.util
import gc

import pytest

from envs import warehouse_v0


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]


def _malloc_in_use():
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallinfo2 = libc.mallinfo2
    except (OSError, AttributeError):
        return None
    mallinfo2.restype = _MallInfo2
    return lambda: mallinfo2().uordblks


def test_many_resets_do_not_grow_the_c_heap():
    in_use = _malloc_in_use()
    if in_use is None:
        pytest.skip("needs glibc's mallinfo2 to read the C heap")
    env = warehouse_v0.parallel_env(layout="tiny", n_robots=8)
    for seed in range(50):  # warm up: caches, the kernels, malloc's own arenas
        env.reset(seed=seed)
    gc.collect()
    before = in_use()
    resets = 300
    for seed in range(resets):
        env.reset(seed=seed)
    gc.collect()
    per_reset = (in_use() - before) / resets
    assert per_reset < 100, f"the C heap grew by {per_reset:.0f} bytes per reset"  # a Buffer per reset: ~1 KB here
