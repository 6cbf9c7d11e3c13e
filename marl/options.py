"""Command-line options mapped to the fields of a config dataclass, for the env and learner registries.

An :class:`Option` names a flag, the config field it sets and a help text; its default is
read from the dataclass (never repeated), so the CLI and the config cannot disagree. The
registries (:mod:`envs.registry`, :mod:`policies.registry`) hold the options; the app adds
them to its parsers with :func:`add_flag`.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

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


def add_flag(group, option: Option, default, defaults_text: str | None = None) -> None:
    """Add ``option`` to an argparse parser or group, with argparse default None (so that "not given"
    is seen), its type from ``default`` (``store_true`` for a bool), and the default in the help."""
    if isinstance(default, bool):
        group.add_argument(option.flag, dest=option.dest, action="store_true", default=None, help=option.help)
        return
    kind = str if option.parse is not None or default is None else type(default)
    shown = defaults_text if defaults_text is not None else shown_value(default)
    group.add_argument(option.flag, dest=option.dest, type=kind, default=None, help=f"{option.help} (default {shown})")


def add_options(parser: argparse.ArgumentParser, owners, shared_title: str, keep=lambda option: True) -> None:
    """The options of several owners (env entries, algorithms: each with ``name``, ``options`` and
    ``default(option)``) that ``keep`` accepts, each flag once: a flag several owners share, such as
    ``--layout``, goes in the ``shared_title`` group with every owner's default in its help (each
    fills in its own)."""
    by_flag: dict[str, list] = {}
    for owner in owners:
        for option in owner.options:
            if keep(option):
                by_flag.setdefault(option.flag, []).append((owner, option))
    groups: dict[str, Any] = {}  # argument groups by title
    for flag, users in by_flag.items():
        shared = len(users) > 1
        title = shared_title if shared else f"{users[0][0].name} options"
        if title not in groups:
            groups[title] = parser.add_argument_group(title)
        owner, option = users[0]
        defaults = ", ".join(f"{o.name}: {shown_value(o.default(opt))}" for o, opt in users) if shared else None
        add_flag(groups[title], option, owner.default(option), defaults)


def flag_named(message: str, options) -> str:
    """An error message from a config, retold in the words the user typed: a leading ``field:``
    becomes the option's flag (``"--lr: ..."``), and so does any other mention of a field with an
    underscore (a word no user types)."""
    for option in options:
        if message.startswith(f"{option.field}:"):
            message = option.flag + message[len(option.field):]
        if "_" in option.field:
            message = re.sub(rf"\b{re.escape(option.field)}\b", option.flag, message)
    return message


def given(options, args: argparse.Namespace) -> dict:
    """``{field: value}`` of the options given on the command line (parsed)."""
    out = {}
    for option in options:
        value = getattr(args, option.dest, None)
        if value is not None and isinstance(value, str) and option.parse is not None:
            try:
                value = option.parse(value)
            except ValueError as error:
                raise ValueError(f"{option.flag}: {error}") from None
        if value is not None:
            out[option.field] = value
    return out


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
