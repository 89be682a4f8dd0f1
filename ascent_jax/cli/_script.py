"""How the experiments run: every core, the compilation cache, a one-line error and exit
status 2 on bad input."""

import argparse
import contextlib
import io
import os
import signal
import sys
import threading
import warnings

__all__ = ["ScriptParser", "run_script"]

CONFIG_HELP = ("a configuration file (TOML: [vehicle], [scenario], [catalogue], [target]; "
               "`python -m ascent_jax config --print` writes the defaults); default: the "
               "library defaults")

CACHE_HELP = ("do not use the persistent compilation cache (default: on, in "
              "$ASCENT_JAX_CACHE_DIR, else $XDG_CACHE_HOME/ascent_jax, else "
              "~/.cache/ascent_jax)")


INTERRUPTED = "error: interrupted (SIGINT)"
"""The one line of an interrupted command or experiment (exit status 130)."""


_REPEAT_S = 0.05  # how soon a swallowed interrupt is raised again, s


@contextlib.contextmanager
def sticky_interrupt():
    """Within it, a SIGINT raises KeyboardInterrupt, and raises it again every 50 ms until it
    leaves the block. Why: Python drops an exception raised inside a garbage-collector
    callback (JAX registers one, `_xla_gc_callback`), and an interrupt that lands there would
    let the command finish and write its results as if nothing had happened. Where SIGINT is
    ignored (a background job) or not Python's default, or SIGALRM is missing (Windows), or
    not on the main thread, it changes nothing."""
    usable = (hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
              and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    if not usable:
        yield
        return
    pending = []

    def on_interrupt(signum, frame):
        pending.append(signum)
        signal.setitimer(signal.ITIMER_REAL, _REPEAT_S, _REPEAT_S)
        raise KeyboardInterrupt

    def again(signum, frame):
        if pending:
            raise KeyboardInterrupt

    def unraisable(report, hook=sys.unraisablehook):
        # The dropped interrupt is raised again: its "Exception ignored" report is noise.
        if not isinstance(report.exc_value, KeyboardInterrupt):
            hook(report)

    old_alarm, old_hook = signal.signal(signal.SIGALRM, again), sys.unraisablehook
    signal.signal(signal.SIGINT, on_interrupt)
    sys.unraisablehook = unraisable
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGALRM, old_alarm)
        sys.unraisablehook = old_hook


def start_cache(enabled: bool) -> bool:
    """`use_compilation_cache(enabled)`, its warning (a folder that cannot be written) on one
    line of stderr; whether the cache is on."""
    from ..runtime import use_compilation_cache

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        folder = use_compilation_cache(enabled)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    return folder is not None


def stdout_closed() -> int:
    """The exit status of a command whose reader went away (`... | head -3`): 141, the status
    of a process ended by SIGPIPE, without a traceback. Stdout is pointed at os.devnull, so
    that the interpreter's last flush does not fail again on the closed pipe."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
        pass  # a stdout without a file descriptor (captured) has nothing to flush to a pipe
    return 141


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


class OneLineParser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (exit status 2), like every other error, and
    any negative number as the value of an option that takes one (`--latitude -1e-1`)."""

    def error(self, message):
        self.exit(2, f"error: {self.prog}: {message} (see --help)\n")

    def parse_known_args(self, args=None, namespace=None):
        args = sys.argv[1:] if args is None else list(args)
        return super().parse_known_args(self._negative_values_attached(args), namespace)

    def _negative_values_attached(self, args: list[str]) -> list[str]:
        """`--flag -1e-1` as `--flag=-1e-1` where --flag (or a unique abbreviation of it)
        takes one value. Why: argparse (Python 3.11) takes only -1 and -0.5 for negative
        numbers; -1e-1, -1E2 and -inf look like options to it, and it refused the flag with
        "expected one argument", naming neither the value nor the range."""
        single = [s for a in self._actions if a.nargs is None and a.option_strings
                  for s in a.option_strings]
        out, k = [], 0
        while k < len(args):
            arg, nxt = args[k], args[k + 1] if k + 1 < len(args) else ""
            if arg == "--":
                return out + args[k:]
            named = [s for s in single if s == arg] or (
                [s for s in single if s.startswith(arg)] if arg.startswith("--") else [])
            if len(named) == 1 and nxt.startswith("-") and _is_number(nxt):
                out.append(f"{arg}={nxt}")
                k += 2
            else:
                out.append(arg)
                k += 1
        return out


class ScriptParser(OneLineParser):
    """An experiment's argument parser: `--no-cache` and `--config FILE.toml` besides the
    experiment's own options, usage errors on one line with exit status 2, and the compilation
    cache turned on (or off) as soon as the arguments are parsed, before anything is compiled.

    After `parse_args`, `args.config` is a `Config` (`ascent_jax.load_config`): the file's, or
    the library defaults when no file is given. A bad file is one line and exit status 2. Take
    the inputs from it: `args.config.vehicle`, `.scenario`, `.catalogue`, `.target`.
    With study_config=False there is no such option: the experiment reads its own file (a
    staged vehicle's, for example).
    """

    def __init__(self, *args, study_config: bool = True, **kwargs):
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)
        self._study_config = study_config
        self.add_argument("--no-cache", action="store_true", help=CACHE_HELP)
        if study_config:
            self.add_argument("--config", metavar="FILE.toml", default=None, help=CONFIG_HELP)

    def parse_args(self, args=None, namespace=None):
        from ..io import load_config

        parsed = super().parse_args(args, namespace)
        try:
            start_cache(not parsed.no_cache)
            if self._study_config:
                parsed.config = load_config(parsed.config)
        except ValueError as err:
            self.exit(2, f"error: {err}\n")
        return parsed


def run_script(main, argv=None) -> int:
    """Run an experiment's `main(argv)` as the command line runs a subcommand: one XLA host
    device per core (unless XLA_FLAGS is set), a ValueError (bad input, a busy or unwritable
    output folder) printed as one line with exit status 2, an interrupt (SIGINT) as one
    line with exit status 130, and a reader gone away (`| head`) as exit status 141."""
    from ..runtime import use_all_cores

    use_all_cores()
    try:
        with sticky_interrupt():
            status = main(argv) or 0
        sys.stdout.flush()
        return status
    except BrokenPipeError:
        return stdout_closed()
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        return 130
