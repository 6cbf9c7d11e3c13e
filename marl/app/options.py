"""The argparse glue of the ``marl`` command: declared options (:class:`marl.options.Option`) as
flags, the values given back as parameters, and the library's errors retold in the flags' words.

The library speaks parameters (``steps: must be ...``, ``n_robots: must lie in ...``); the CLI
speaks flags, so every error that reaches the user from a command goes through
:func:`flag_named` with the options that command offers.
"""

from __future__ import annotations

import argparse
import re
from typing import Any

from marl.options import Option, shown_value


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


# --- env options ------------------------------------------------------------------------------------


def add_env_options(parser: argparse.ArgumentParser, entries, train: bool = False) -> None:
    """Every env's CLI options (training-only ones too when ``train``), each flag once."""
    add_options(parser, entries, "options of every env", keep=lambda option: train or not option.train_only)


def refuse_other_envs_options(entry, entries, args: argparse.Namespace) -> None:
    """A ValueError for an option given on the command line that ``entry`` does not have, naming
    the envs it belongs to (``--robots: an option of warehouse, not of hide_and_seek``): the parser
    offers every env's options, and one the chosen env lacks would otherwise be dropped unseen."""
    mine = {option.flag for option in entry.options}
    owners: dict[str, list[str]] = {}
    for other in entries:
        for option in other.options:
            if option.flag not in mine and getattr(args, option.dest, None) is not None:
                owners.setdefault(option.flag, []).append(other.name)
    for flag, names in owners.items():
        owners = sorted(set(names))
        listed = owners[0] if len(owners) == 1 else f"{', '.join(owners[:-1])} and {owners[-1]}"
        raise ValueError(f"{flag}: an option of {listed}, not of {entry.name}")


def env_kwargs(entry, args: argparse.Namespace, train: bool = False) -> dict:
    """The ``parallel_env`` keywords of parsed CLI arguments: the evaluated env's, or (``train=True``)
    the training-only overrides (options of other envs: :func:`refuse_other_envs_options`)."""
    out = {}
    for option in entry.options:
        if option.train_only != train:
            continue
        value = getattr(args, option.dest, None)
        default = entry.default(option)
        if value is None:
            value = default
        if isinstance(default, bool) and not value:
            continue  # flags are recorded only when given
        if option.train_only and value == entry.config_default(option.field):
            continue  # a training override equal to the env's own value changes nothing
        if isinstance(value, str) and option.parse is not None:
            try:
                value = option.parse(value)
            except ValueError as error:
                raise ValueError(flag_named(str(error), entry.options)) from None
        out[option.field] = value
    return out


def check_env_kwargs(entry, kwargs: dict) -> None:
    """Build the config of ``kwargs`` once, so a bad value is refused before anything runs, and in
    the words the user typed: a config field that a CLI option sets is named by its flag
    (``--robots: must lie in ...``, not ``n_robots: ...``)."""
    try:
        entry.config_class()(**kwargs)
    except ValueError as error:
        raise ValueError(flag_named(str(error), entry.options)) from None


# --- algorithm options ------------------------------------------------------------------------------


def add_algorithm_options(parser: argparse.ArgumentParser, algorithms) -> None:
    """Every algorithm's hyper-parameter options (``--gamma`` and the like once, for all)."""
    add_options(parser, [a for a in algorithms.values() if a.config is not None], "options of every algorithm")


def algo_config(algorithms, algo: str, args: argparse.Namespace) -> dict:
    """The ``algo_config`` of a run from the options given on the command line (validated; an
    error names the flag). Options of other algorithms are refused."""
    algorithm = algorithms[algo]
    mine = {option.flag for option in algorithm.options}
    for other in algorithms.values():
        for option in other.options:
            if option.flag not in mine and getattr(args, option.dest, None) is not None:
                raise ValueError(f"{option.flag}: an option of --algo {other.name}, not of {algo}")
    config = given(algorithm.options, args)
    if algorithm.config is not None:
        try:
            algorithm.config(**config)
        except ValueError as error:
            raise ValueError(flag_named(str(error), algorithm.options)) from None
    return {k: list(v) if isinstance(v, tuple) else v for k, v in config.items()}


# --- errors in the flags' words ---------------------------------------------------------------------


def in_flag_words(message: str, parser: argparse.ArgumentParser) -> str:
    """A library error retold for the command line: a leading ``parameter:`` that one of
    ``parser``'s flags sets (the flag's ``dest``) becomes that flag (``steps: ...`` ->
    ``--steps: ...``, ``checkpoint_every: ...`` -> ``--checkpoint-every: ...``). Config fields
    that an env's or an algorithm's option sets under another name (``n_robots`` for
    ``--robots``) are retold where their options are read (:func:`check_env_kwargs`,
    :func:`algo_config`)."""
    head, sep, rest = message.partition(":")
    if not sep:
        return message
    for action in parser._actions:  # argparse lists a parser's actions only there
        long_flags = [flag for flag in action.option_strings if flag.startswith("--")]
        if long_flags and action.dest == head:
            return long_flags[-1] + sep + rest
    return message
