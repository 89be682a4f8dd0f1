"""Pieces shared by the subcommands: the input error, number checks and the help text."""

import math

ALL_CORES_HELP = ("Runs on every CPU core: one XLA host device per core, unless XLA_FLAGS is "
                  "set in the environment (then it is used as given).")


class CLIError(Exception):
    """Bad command-line input; the message names the field and the value."""


def nonnegative(field: str, value: float) -> float:
    if not math.isfinite(value) or value < 0:
        raise CLIError(f"{field} = {value:g} is outside the valid range [0, inf)")
    return value


def positive(field: str, value: float) -> float:
    if not math.isfinite(value) or value <= 0:
        raise CLIError(f"{field} = {value:g} is outside the valid range (0, inf)")
    return value


def motor_codes(field: str, codes, catalogue, stages=(1, 2, 3)) -> list[str]:
    """Catalogue codes, one per stage in `stages`, case-insensitive; every wrong one is named."""
    codes = [c.strip().upper() for item in codes for c in item.replace(",", " ").split()]
    if len(codes) != len(stages):
        raise CLIError(f"{field} = {' '.join(codes)} has {len(codes)} codes; expected "
                       f"{len(stages)} (one per stage, e.g. 1D 2B 3C)")
    bad = []
    for stage, code in zip(stages, codes, strict=True):
        valid = [m.code for m in catalogue.stage(stage)]
        if code not in valid:
            bad.append(f"{field}[{stage}] = {code!r} is not a stage-{stage} motor "
                       f"(valid: {', '.join(valid)})")
    if bad:
        raise CLIError("; ".join(bad))
    return codes


def config_help(applies: str) -> str:
    """The help of a command's --config option; `applies` says which sections it uses."""
    return ("a configuration file (TOML; `python -m ascent_jax config --print` writes the "
            f"defaults, every key commented). {applies} Flags given explicitly override it.")


def add_config_option(parser, applies: str) -> None:
    parser.add_argument("--config", metavar="FILE.toml", default=None,
                        help=config_help(applies))


def load_config_option(args):
    """The Config of `--config` (the defaults when none was given); ValueError on a bad file."""
    from ..io._config import load_config

    return load_config(args.config)
