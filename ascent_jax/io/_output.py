"""Result folders that never lose or garble a result.

`OutputFolder(path)` is the folder one run writes into:

- it is checked before any work: a folder that cannot be created or written is a ValueError
  naming it;
- it is held for the run with an exclusive lock (`flock` on `.ascent_jax.lock` inside it), so a
  second run into the same folder refuses at once with `FolderInUse`, instead of overwriting;
- every file is written atomically: a temporary `.tmp-*` file in the same folder, then a rename,
  with the mode the umask gives; a temporary file is removed on any normal or signalled exit,
  and one left by a killed run (SIGKILL) is removed the next time the folder is held.

Write the file that says "this run is complete" (the result file) last.
"""

import contextlib
import csv
import fcntl
import os
import signal
import tempfile

__all__ = ["FolderInUse", "OutputFolder"]

_LOCK_NAME = ".ascent_jax.lock"
_TMP_PREFIX = ".tmp-"


class FolderInUse(ValueError):
    """Another run holds the output folder."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_writable_folder(path) -> str:
    """Create `path` if needed and check that files can be made in it; returns it as str."""
    path = os.fspath(path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as err:
        raise ValueError(f"--out = {path!r} cannot be created: {err.strerror}") from None
    if not os.path.isdir(path):
        raise ValueError(f"--out = {path!r} exists and is not a folder")
    if not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"--out = {path!r} is not writable")
    return path


class OutputFolder:
    """A result folder held for one run (see the module docstring). Use as a context manager."""

    def __init__(self, path):
        self.path = check_writable_folder(path)
        self._lock = None
        self._temps: set[str] = set()
        self.written: list[str] = []

    # ---- holding the folder --------------------------------------------------------------

    def __enter__(self) -> "OutputFolder":
        lock_path = os.path.join(self.path, _LOCK_NAME)
        try:
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        except OSError as err:
            raise ValueError(f"--out = {self.path!r} is not writable: {err.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise FolderInUse(f"--out = {self.path!r} is in use by another run (pid {owner}); "
                              "wait for it or choose another folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self._lock = fd
        self._clean_stale()
        self._previous = {}
        # SIGTERM and SIGHUP become SystemExit, so that `finally` blocks remove temp files.
        for sig in (signal.SIGTERM, signal.SIGHUP):
            with contextlib.suppress(ValueError):  # not the main thread
                self._previous[sig] = signal.signal(sig, _raise_exit)
        return self

    def __exit__(self, *exc):
        for path in list(self._temps):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
        self._temps.clear()
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        if self._lock is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(os.path.join(self.path, _LOCK_NAME))
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            os.close(self._lock)
            self._lock = None
        return False

    def _clean_stale(self):
        # Only a holder of the lock gets here, so no other run owns these.
        for name in os.listdir(self.path):
            if name.startswith(_TMP_PREFIX):
                with contextlib.suppress(FileNotFoundError, IsADirectoryError):
                    os.unlink(os.path.join(self.path, name))

    # ---- atomic writes -------------------------------------------------------------------

    @contextlib.contextmanager
    def _atomic(self, name: str, mode: str):
        if self._lock is None:
            raise RuntimeError("OutputFolder must be entered (with ...) before writing")
        final = os.path.join(self.path, name)
        fd, tmp = tempfile.mkstemp(prefix=_TMP_PREFIX, suffix="-" + name, dir=self.path)
        self._temps.add(tmp)
        try:
            with os.fdopen(fd, mode, **({} if "b" in mode else dict(newline="",
                                                                      encoding="utf-8"))) as fh:
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(tmp, 0o666 & ~_umask())
            os.replace(tmp, final)
            self.written.append(final)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
            self._temps.discard(tmp)

    def write_text(self, name: str, text: str) -> str:
        """Write `text` (UTF-8) to `name` atomically; returns the file's path."""
        with self._atomic(name, "w") as fh:
            fh.write(text)
        return os.path.join(self.path, name)

    def write_json(self, name: str, data) -> str:
        """Write `data` as indented JSON atomically; non-finite numbers become null."""
        import json

        from ._records import json_safe

        return self.write_text(name, json.dumps(json_safe(data), indent=2,
                                                allow_nan=False) + "\n")

    def write_csv(self, name: str, header, rows) -> str:
        """Write a CSV (header row, then `rows`, an iterable of sequences) atomically."""
        with self._atomic(name, "w") as fh:
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(header)
            writer.writerows(rows)
        return os.path.join(self.path, name)

    def open(self, name: str, mode: str = "wb"):
        """A file object for `name` ("w" text or "wb" binary) that becomes the file atomically
        when the `with` block ends without error, e.g. for a plotting function that takes a
        path or a file: `with out.open("fig.png") as fh: plot(..., fh)`."""
        if mode not in ("w", "wb"):
            raise ValueError(f"mode = {mode!r} is not one of ('w', 'wb')")
        return self._atomic(name, mode)


def _raise_exit(signum, frame):
    raise SystemExit(128 + signum)
