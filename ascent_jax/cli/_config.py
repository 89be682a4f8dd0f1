"""`python -m ascent_jax config`: write the default configuration TOML, or check a file."""

from ._common import CLIError, load_config_option


def _cmd_config(args) -> int:
    from ..io import default_config_toml

    if not args.print and args.config is None:
        raise CLIError("config: nothing to do; give --print (the defaults as TOML) and/or "
                       "--config FILE.toml (check a file)")
    if args.config is None:
        print(default_config_toml(), end="")
        return 0
    config = load_config_option(args)
    if args.print:
        print(config.to_toml(), end="")
    else:
        print(f"{args.config}: a valid configuration (set: "
              f"{', '.join(sorted(config.given)) or 'nothing; all defaults'})")
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "config", help="write the default configuration TOML, or check one",
        description="Configuration files hold the sections [vehicle], [scenario], "
                    "[catalogue], [target], [motors] (the motors fly and dispersion fly when "
                    "none is given), [steering] (a steering program of the thrust) and "
                    "[guidance] (ignition triggers and closed-loop steering) that "
                    "fly, sweep, dispersion, calibrate, reference and the experiments take "
                    "with --config FILE.toml; each command's --help says which sections it "
                    "uses. `config --print > my.toml` writes the defaults, every key with its "
                    "unit and range; edit the keys you need and delete the rest.")
    p.add_argument("--print", action="store_true",
                   help="write the configuration as commented TOML to stdout: the defaults, "
                        "or with --config the effective settings of that file")
    p.add_argument("--config", metavar="FILE.toml", default=None,
                   help="a configuration file to check (one line: valid, or the error and "
                        "exit status 2); with --print, write its effective settings")
    p.set_defaults(func=_cmd_config)


__all__ = ["register"]
