"""Command line: `python -m ascent_jax fly | sweep | reference | dispersion | calibrate | config |
motor`, and the parser and runner the experiments share (`ScriptParser`, `run_script`).

One module per subcommand. Each validates its input and exits with status 2 and one line
naming the field and the value on bad input; the physics lives in the library, not here.
"""

import argparse
import sys

from ._common import ALL_CORES_HELP, CLIError
from ._script import CACHE_HELP, INTERRUPTED, OneLineParser, start_cache, sticky_interrupt
from ._script import ScriptParser as ScriptParser
from ._script import run_script as run_script

__all__ = ["ScriptParser", "build_parser", "main", "run_script"]


def build_parser() -> argparse.ArgumentParser:
    from . import _calibrate, _config, _dispersion, _fly, _motor, _reference, _sweep

    parser = OneLineParser(
        prog="python -m ascent_jax",
        description="Simulate, sweep and design the ascent of a three-stage solid launcher. "
                    "The model is described in docs/model.md.",
        epilog=ALL_CORES_HELP)
    sub = parser.add_subparsers(dest="command", required=True)
    for module in (_fly, _sweep, _reference, _dispersion, _calibrate, _config, _motor):
        module.register(sub)
    for command in sub.choices.values():
        command.add_argument("--no-cache", action="store_true", help=CACHE_HELP)
    return parser


def main(argv: list[str] | None = None) -> int:
    from ..runtime import use_all_cores

    use_all_cores()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with sticky_interrupt():
            start_cache(not args.no_cache)
            return args.func(args)
    except (CLIError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        return 130
