"""How the experiments run: every core, a one-line error and exit status 2 on bad input."""

import sys

from ._devices import use_all_cores

__all__ = ["run_script"]


def run_script(main, argv=None) -> int:
    """Run an experiment's `main(argv)` as the command line runs a subcommand: one XLA host
    device per core (unless XLA_FLAGS is set), and a ValueError (bad input, a busy or
    unwritable output folder) printed as one line with exit status 2."""
    use_all_cores()
    try:
        return main(argv) or 0
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
