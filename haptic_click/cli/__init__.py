"""The `haptic-click` command (`main`): simulate, import, train, evaluate, qlearn, reproduce, view.

* `app.py`: the argument parser and `main` (one-line errors, exit codes, signals);
* `commands.py`: one function per subcommand;
* `types.py`: the argument types (counts, fractions, ports, seed lists).

Importing it loads neither torch nor the simulator's kernel: each subcommand imports what it needs.
"""

from __future__ import annotations

from .app import COMMANDS, CLIError, build_parser, main

__all__ = ["COMMANDS", "CLIError", "build_parser", "main"]
