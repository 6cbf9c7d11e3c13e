"""One module per ``marl`` subcommand (see :mod:`marl.app.cli`)."""
