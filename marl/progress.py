"""Progress bars that suit where they are written: tqdm's live bar on a terminal, a line every few percent in a log.

tqdm redraws its bar with ``\\r`` many times a second; written to a file or a pipe (CI, ``nohup``,
``2> train.log``) that is thousands of updates on one "line". :func:`tqdm` takes tqdm's own
arguments and gives tqdm's bar when its stream is a terminal, and otherwise a :class:`LineBar`:
the same counts and rates, one plain line at the start, at every ``every_percent`` (5) of the
total (every 30 s where there is no total) and at the end.
"""

from __future__ import annotations

import sys
import time

from tqdm import tqdm as _tqdm

#: A log line: no bar drawing, the figures tqdm shows beside it.
LINE_FORMAT = "{desc}: {percentage:3.0f}% | {n_fmt}/{total_fmt} [{elapsed}<{remaining}, {rate_fmt}{postfix}]"
UNTOTALLED_FORMAT = "{desc}: {n_fmt} [{elapsed}, {rate_fmt}{postfix}]"


def tqdm(iterable=None, *args, every_percent: float = 5, **kwargs):
    """``tqdm.tqdm(iterable, ...)`` on a terminal, else a :class:`LineBar` with the same arguments."""
    stream = kwargs.get("file") or sys.stderr
    if kwargs.get("disable") or _is_terminal(stream):
        return _tqdm(iterable, *args, **kwargs)
    return LineBar(iterable, *args, every_percent=every_percent, **kwargs)


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class LineBar(_tqdm):
    """A tqdm that writes whole lines, each ``every_percent`` of the total (or each 30 s), never ``\\r``."""

    SECONDS = 30.0  # without a total: a line this often

    def __init__(self, iterable=None, *args, every_percent: float = 5, **kwargs):
        if not 0 < every_percent <= 100:
            raise ValueError(f"every_percent: must lie in (0, 100], got {every_percent!r}")
        self._every, self._next_percent, self._next_time, self._last_line = float(every_percent), 0.0, 0.0, None
        kwargs.setdefault("file", sys.stderr)
        kwargs.update(mininterval=0, miniters=1)  # every update reaches display(), which decides
        total = kwargs.get("total", len(iterable) if hasattr(iterable, "__len__") else None)
        kwargs.setdefault("bar_format", LINE_FORMAT if total else UNTOTALLED_FORMAT)
        super().__init__(iterable, *args, **kwargs)

    def display(self, msg=None, pos=None):
        if msg == "":  # tqdm clearing its bar: nothing to clear in a log
            return True
        if self.total:
            percent = 100.0 * self.n / self.total
            if percent < self._next_percent:
                return True
            self._next_percent = (percent // self._every + 1) * self._every
        else:
            now = time.monotonic()
            if now < self._next_time:
                return True
            self._next_time = now + self.SECONDS
        self._write_line()
        return True

    def _write_line(self) -> None:
        line = self.__str__()
        if line != self._last_line:
            self.fp.write(line + "\n")
            self.fp.flush()
            self._last_line, self._last_n = line, self.n

    def close(self):
        if getattr(self, "disable", True):  # (also a bar whose construction failed: tqdm's __del__ closes it)
            return
        if self.leave is not False and self.n != getattr(self, "_last_n", None):  # the last count not yet written
            self._ema_dt = lambda: None  # the overall rate, as tqdm's own last line
            self._write_line()
        self.disable = True
        self._decr_instances(self)
