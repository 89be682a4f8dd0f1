"""The line a command prints on stderr while XLA compiles (docs/architecture.md, "Compiled
programs"): a cold run spends tens of seconds there, and said nothing."""

import contextlib
import sys
import threading
import time

__all__ = ["compile_notice"]

# JAX's own monitoring events (jax.monitoring, public): a request to the persistent cache is
# recorded before XLA compiles, its hit or miss after. The duration of a "compile" is recorded
# for a cache hit too (the read), so it counts only with the cache off.
_REQUEST = "/jax/compilation_cache/compile_requests_use_cache"
_HIT = "/jax/compilation_cache/cache_hits"
_MISS = "/jax/compilation_cache/cache_misses"
_COMPILED = "/jax/core/compile/backend_compile_duration"

_UNANSWERED_S = 1.0  # a cache request unanswered this long is a compile under way (reading a
# large cached executable takes 0.2 s on two busy cores), s
_RECENT_S = 1.0  # a compile that ended this recently counts as compiling now, s
_TICK_S = 0.1  # how often the watcher looks, s

_OPEN = []  # the blocks now open, innermost last: only the innermost one speaks


class _Watch:
    """What JAX has reported since the block began, and whether the line is due."""

    def __init__(self, what: str, cached: bool, after_s: float):
        self.what, self.cached, self.after_s = what, cached, after_s
        self.t0 = time.monotonic()
        self.asked = None  # when a cache request now unanswered was made
        self.compiled = None  # when the last compile ended
        self.told = False
        self.lock = threading.Lock()

    def on_event(self, event, **_):
        if event not in (_REQUEST, _HIT, _MISS):
            return
        with self.lock:
            now = time.monotonic()
            self.asked = now if event == _REQUEST else None
            if event == _MISS:
                self.compiled = now
        self.check()

    def on_duration(self, event, duration, **_):
        if event != _COMPILED or self.cached:
            return
        with self.lock:
            self.compiled = time.monotonic()
        self.check()

    def _compiling(self, now: float) -> bool:
        if self.asked is not None and now - self.asked >= _UNANSWERED_S:
            return True
        return self.compiled is not None and now - self.compiled <= _RECENT_S

    def check(self) -> None:
        with self.lock:
            now = time.monotonic()
            if (self.told or _OPEN[-1:] != [self] or now - self.t0 < self.after_s
                    or not self._compiling(now)):
                return
            self.told = True
        why = "first run, cached after" if self.cached else "the cache is off: every run compiles"
        _say(f"compiling {self.what} ({why}) ...")


def _say(line: str) -> None:
    """One line on stderr, above a progress bar when one is drawn."""
    tqdm = sys.modules.get("tqdm")
    if tqdm is not None:
        tqdm.tqdm.write(line, file=sys.stderr)
    else:
        print(line, file=sys.stderr, flush=True)


@contextlib.contextmanager
def compile_notice(what: str, *, enabled: bool = True, cached: bool = True,
                   after_s: float = 1.0):
    """Within it, once the block has run `after_s` s and XLA is compiling (a cache request
    it has not answered, or a compile that just ended), print one line on stderr:
    "compiling WHAT (first run, cached after) ...". A run served by the cache compiles
    nothing and prints nothing; so does a block that ends sooner. `cached`: whether the
    persistent cache is on (only the wording changes). Never on stdout: `--json` output stays
    JSON. A later stretch of compiling (after a progress bar) gets a block of its own."""
    if not enabled:
        yield
        return
    import jax.monitoring as monitoring

    watch = _Watch(what, cached, after_s)
    stop = threading.Event()
    monitoring.register_event_listener(watch.on_event)
    monitoring.register_event_duration_secs_listener(watch.on_duration)
    # A long compile reports nothing until it ends: the watcher sees its request waiting.
    watcher = threading.Thread(target=_watch, args=(watch, stop), daemon=True)
    watcher.start()
    _OPEN.append(watch)
    try:
        yield
    finally:
        _OPEN.remove(watch)
        stop.set()
        watcher.join()
        monitoring.unregister_event_listener(watch.on_event)
        monitoring.unregister_event_duration_listener(watch.on_duration)


def _watch(watch: _Watch, stop: threading.Event) -> None:
    while not stop.wait(_TICK_S):
        watch.check()
