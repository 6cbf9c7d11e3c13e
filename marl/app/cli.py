"""The ``marl`` command: ``marl render | solve | bench ...``.

Each subcommand lives in its own module under :mod:`marl.app.commands` with an
``add_arguments(parser)`` and a ``run(args) -> int``; modules are imported
only when their command runs, so ``marl --help`` stays fast. Errors that a
user caused (a :class:`ValueError` from argument checking, or a flag argparse
refuses) print one clear line and exit with status 2, never a traceback or a page of usage; Ctrl-C prints one line and exits
with status 130 (``marl train`` checkpoints first and says how to resume).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from marl.app.options import in_flag_words

#: subcommand -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "render": ("marl.app.commands.render", "run an env headless and write PNG frames, a GIF (and MP4)"),
    "train": ("marl.app.commands.train", "train agents (shared PPO or independent Q-learners) and write a run folder"),
    "eval": ("marl.app.commands.eval", "evaluate a trained run against random play and the upper reference"),
    "solve": ("marl.app.commands.solve", "solve a grid world (TOML spec or shipped name), or an env that has an exact solution, exactly"),
    # Add new subcommands here, one line each: "name": ("marl.app.commands.name", "help").
}


class OneLineErrors(argparse.ArgumentParser):
    """argparse whose errors are the project's one line (``marl train: error: ...``) and point at
    ``--help``, instead of the whole usage first; the subcommands' parsers are of this class too."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (`{self.prog} --help` lists the options)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrors(prog="marl", description="marl-arena: multi-agent RL in 2D physics")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parser.commands = {}  # each command's own parser, whose flags name the parameters in its errors
    for name, (module, help_text) in COMMANDS.items():
        command = parser.commands[name] = sub.add_parser(name, help=help_text, description=help_text)
        importlib.import_module(module).add_arguments(command)
        command.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(importlib.import_module(args._module).run(args) or 0)
    except ValueError as error:  # the library names parameters; the user typed flags
        print(f"marl {args.command}: error: {in_flag_words(str(error), parser.commands[args.command])}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as interrupt:  # Ctrl-C: one line (training saves a checkpoint first), status 130
        print(f"\nmarl {args.command}: {interrupt or 'interrupted'}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
