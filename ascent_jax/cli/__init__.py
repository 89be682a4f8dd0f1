"""Command line: `python -m ascent_jax fly | sweep | reference | dispersion | calibrate | config |
motor`, and the parser and runner the experiments share (`ScriptParser`, `run_script`).

One module per subcommand. Each validates its input and exits with status 2 and one line
naming the field and the value on bad input; the physics lives in the library, not here.
"""

import argparse
import sys

from ._common import ALL_CORES_HELP as _ALL_CORES_HELP
from ._common import CLIError as _CLIError
from ._script import CACHE_HELP as _CACHE_HELP
from ._script import INTERRUPTED as INTERRUPTED
from ._script import OneLineParser as _OneLineParser
from ._script import ScriptParser as ScriptParser
from ._script import run_script as run_script
from ._script import start_cache as _start_cache
from ._script import stdout_closed as _stdout_closed
from ._script import sticky_interrupt as _sticky_interrupt

__all__ = ["INTERRUPTED", "ScriptParser", "build_parser", "main", "run_script"]


def build_parser() -> argparse.ArgumentParser:
    from . import _calibrate, _config, _dispersion, _fly, _motor, _reference, _sweep

    parser = _OneLineParser(
        prog="python -m ascent_jax",
        description="Simulate, sweep and design the ascent of a three-stage solid launcher. "
                    "The model is described in docs/model.md.",
        epilog=_ALL_CORES_HELP)
    sub = parser.add_subparsers(dest="command", required=True)
    for module in (_fly, _sweep, _reference, _dispersion, _calibrate, _config, _motor):
        module.register(sub)
    for command in sub.choices.values():
        command.add_argument("--no-cache", action="store_true", help=_CACHE_HELP)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        try:
            return _main(argv)
        finally:
            # Here, not at the interpreter's exit, where a reader gone away is a traceback.
            sys.stdout.flush()
    except BrokenPipeError:
        return _stdout_closed()


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    # The library, JAX first, from here on: --help and a usage error have answered without it
    # (docs/architecture.md, "The command line starts light").
    from ..runtime import use_all_cores

    use_all_cores()
    try:
        with _sticky_interrupt():
            args.cache_on = _start_cache(not args.no_cache)
            return args.func(args)
    except (_CLIError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        return 130
