"""Declarations of command-line options: a flag mapped to one parameter (a config field).

An :class:`Option` names a flag, the parameter it sets and a help text; its default is
read from the config dataclass (never repeated), so the CLI and the config cannot
disagree. Each env declares its options in its folder and each algorithm in the learner
registry; the library itself speaks parameters (``n_robots: ...``), and the app's
argparse glue (:mod:`marl.app.options`) adds the flags to its parsers and retells errors
in the flags' words (``--robots: ...``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from marl.floorplan import layout_argument

#: ``Option.default`` when the config field's own default applies.
FROM_CONFIG = object()


@dataclass(frozen=True)
class Option:
    """A CLI option mapped to one field of a config dataclass (an env's, a learner's).

    flag: ``--robots``; field: the config field it sets (``n_robots``); help: what it does
    (the default is appended). parse: turns the typed string into the value (default: the
    type of the config's default; ``bool`` fields become ``store_true`` flags, recorded
    only when given). train_only: a keyword of the *training* env only (e.g. reward
    shaping), recorded in the run's ``train_overrides`` when it differs from the config's
    default. default: the CLI's default when it is not the config's (training options).
    """

    flag: str
    field: str
    help: str
    parse: Callable[[str], Any] | None = None
    train_only: bool = False
    default: Any = FROM_CONFIG

    @property
    def dest(self) -> str:
        return self.flag.lstrip("-").replace("-", "_")


def config_default(config_class: type, field: str):
    """The default of ``field`` in the dataclass ``config_class``."""
    fields = {f.name: f for f in dataclasses.fields(config_class)}
    if field not in fields:
        raise ValueError(f"option field {field!r} is not a field of {config_class.__name__}")
    return fields[field].default


def shown_value(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value)
    return str(value)


def int_tuple(text: str) -> tuple[int, ...]:
    """``"64,64"`` -> ``(64, 64)``: layer sizes and the like."""
    try:
        values = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        values = ()
    if not values:
        raise ValueError(f"must be comma-separated integers such as 64,64, got {text!r}")
    return values


def integer(parameter: str):
    """A ``parse`` for an option whose config default is None: the typed text as an int, or an error naming ``parameter``."""

    def parse(value: str) -> int:
        try:
            return int(value)
        except ValueError:
            raise ValueError(f"{parameter}: must be an integer, got {value!r}") from None

    return parse


#: Options several envs declare alike (each env lists them among its own).
LAYOUT = Option("--layout", "layout", "built-in layout or a plan file", parse=layout_argument)
MAX_CYCLES = Option("--max-cycles", "max_cycles", "steps per episode")
