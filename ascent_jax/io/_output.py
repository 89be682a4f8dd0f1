"""Result folders that never lose or garble a result.

`OutputFolder(path, result=NAME)` is the folder one run writes into:

- it is checked before any work: a folder that cannot be created or written is a ValueError
  naming it;
- it is held for the run with an exclusive lock (`flock` on `.ascent_jax.lock` inside it), so a
  second run into the same folder refuses at once with `FolderInUse` (naming the holder's pid),
  instead of overwriting. The lock file is never deleted: deleting it while a lock is held
  would let a second run lock a new file of the same name, and two runs would hold the folder;
- a run is complete when its manifest, `.ascent_jax-run.json`, exists: it is written when the
  result file `NAME` is (the file that says "this run is complete", which must be the last
  one the run writes), or when the `with` block ends without error if the run names no result
  file. As soon as a run holds the folder, before it replaces any file, it removes the previous
  run's manifest and result file; so a run that is interrupted at any point (even SIGKILL)
  leaves a folder without a manifest, never a new file beside an old result that seems to
  describe it. `run_complete(path)` is how a reader tells;
- every file is written atomically: a temporary file in the same folder, then a rename, with
  the mode the umask gives. Temporary files are named `.ascent_jax-tmp-<pid>-...`; one is
  removed on any normal or signalled exit, and one left by a killed run (SIGKILL) is removed
  the next time the folder is held. No other file is ever removed, except the previous run's
  manifest and result file, and a folder the run created itself when it wrote nothing.
"""

import contextlib
import csv
import datetime
import fcntl
import json
import os
import re
import signal
import tempfile

__all__ = ["FolderInUse", "MANIFEST_NAME", "OutputFolder", "read_manifest", "run_complete"]

_LOCK_NAME = ".ascent_jax.lock"
_LOCK_TRIES = 100
MANIFEST_NAME = ".ascent_jax-run.json"
"""The manifest of a complete run: which files it wrote, its result file, when and who."""
_TMP_MARKER = ".ascent_jax-tmp-"
# Only files of exactly this form are the project's temporary files (a marker only we write,
# the writer's pid, mkstemp's random part, the final name).
_TMP_PATTERN = re.compile(r"\.ascent_jax-tmp-\d+-[A-Za-z0-9_]+-.+\Z")


class FolderInUse(ValueError):
    """Another run holds the output folder."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _missing_dirs(path: str) -> list[str]:
    """The folders of `path` (itself and its parents) that do not exist, deepest first."""
    missing = []
    current = os.path.abspath(path)
    while not os.path.exists(current):
        missing.append(current)
        parent = os.path.dirname(current)
        if parent == current:
            break
        current = parent
    return missing


def _same_file(fd: int, path: str) -> bool:
    """Whether the open file fd is the file now at path."""
    try:
        at_path = os.stat(path)
    except FileNotFoundError:
        return False
    held = os.fstat(fd)
    return (held.st_dev, held.st_ino) == (at_path.st_dev, at_path.st_ino)


def _make_folder(path) -> tuple[str, list[str]]:
    """Create `path` if needed and check that files can be made in it; returns it as str and
    the folders this made (deepest first)."""
    path = os.fspath(path)
    missing = _missing_dirs(path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as err:
        raise ValueError(f"--out = {path!r} cannot be created: {err.strerror}") from None
    if not os.path.isdir(path):
        raise ValueError(f"--out = {path!r} exists and is not a folder")
    if not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"--out = {path!r} is not writable")
    return path, missing


def read_manifest(path) -> dict | None:
    """The manifest of the run that completed in folder `path`, or None when the last run into
    it did not complete (or nothing ran there)."""
    try:
        with open(os.path.join(os.fspath(path), MANIFEST_NAME), encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError, RecursionError):
        return None
    return data if isinstance(data, dict) and data.get("complete") is True else None


def run_complete(path) -> bool:
    """True when the last run into folder `path` completed: its manifest exists and every file
    it names is there. A run that was interrupted (or is still running) gives False."""
    manifest = read_manifest(path)
    if manifest is None or not isinstance(manifest.get("files"), list):
        return False
    return all(isinstance(n, str) and os.path.isfile(os.path.join(os.fspath(path), n))
               for n in manifest["files"])


class OutputFolder:
    """A result folder held for one run (see the module docstring). Use as a context manager.

    result: the name of the file that says the run is complete (e.g. "summary.json"); written
        last, it brings the manifest with it, and no file can be written after it. None: the
        manifest is written when the `with` block ends without error.
    """

    def __init__(self, path, result: str | None = None):
        if result is not None and (not isinstance(result, str) or not result
                                   or os.path.basename(result) != result):
            raise ValueError(f"result = {result!r} is not a file name")
        self.path, self._created = _make_folder(path)
        self.result = result
        self._lock = None
        self._temps: set[str] = set()
        self._complete = False
        self._previous = {}
        self.written: list[str] = []

    # ---- holding the folder --------------------------------------------------------------

    def __enter__(self) -> "OutputFolder":
        fd = self._acquire()
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self._lock = fd
        self._complete = False
        self.written = []
        try:
            self._clean_stale()
            # The previous run's completion marks go first, before any file is replaced.
            for name in (MANIFEST_NAME, self.result):
                if name is not None:
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(os.path.join(self.path, name))
        except OSError as err:
            self._release()
            raise ValueError(f"--out = {self.path!r} is not writable: {err.strerror}") from None
        self._previous = {}
        # SIGTERM and SIGHUP become SystemExit, so that `finally` blocks remove temp files.
        for sig in (signal.SIGTERM, signal.SIGHUP):
            with contextlib.suppress(ValueError):  # not the main thread
                self._previous[sig] = signal.signal(sig, _raise_exit)
        return self

    def __exit__(self, exc_type, exc, tb):
        try:
            for path in list(self._temps):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(path)
            self._temps.clear()
            if (exc_type is None and self.result is None and self.written
                    and not self._complete and self._lock is not None):
                self._write_manifest()
        finally:
            for sig, handler in self._previous.items():
                signal.signal(sig, handler)
            self._previous = {}
            if self._lock is not None and self._created and not self.written:
                self._remove_created()
            self._release()
        return False

    def _acquire(self) -> int:
        """The lock file's descriptor, locked. A holder that made the folder and wrote nothing
        removes the folder and its lock file on leaving; a run that opened that file before
        it went would hold a lock nobody else sees, so the lock counts only if the file is
        still the one at the path, and otherwise the run starts again on a new folder."""
        lock_path = os.path.join(self.path, _LOCK_NAME)
        for _ in range(_LOCK_TRIES):
            try:
                fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
            except FileNotFoundError:  # the folder went meanwhile: make it again
                self._remake()
                continue
            except OSError as err:
                raise ValueError(f"--out = {self.path!r} is not writable: {err.strerror}") \
                    from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
                os.close(fd)
                raise FolderInUse(f"--out = {self.path!r} is in use by another run (pid "
                                  f"{owner}); wait for it or choose another folder") from None
            if _same_file(fd, lock_path):
                return fd
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
            self._remake()
        raise FolderInUse(f"--out = {self.path!r} is made and removed by other runs again and "
                          "again; wait for them or choose another folder")

    def _remake(self):
        _, created = _make_folder(self.path)
        self._created = created or self._created

    def _release(self):
        if self._lock is not None:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            os.close(self._lock)
            self._lock = None

    def _remove_created(self):
        # A folder this run made and wrote nothing into (it failed or was interrupted) goes
        # again. Only here is the lock file removed: whoever locks a new one meanwhile finds
        # the folder not empty, and it stays.
        with contextlib.suppress(OSError):
            os.unlink(os.path.join(self.path, _LOCK_NAME))
        for folder in self._created:
            try:
                os.rmdir(folder)
            except OSError:
                break

    def _clean_stale(self):
        # Only a holder of the lock gets here, so no other run owns these; a user's own files
        # (whatever their name) are never touched.
        for name in os.listdir(self.path):
            if _TMP_PATTERN.match(name):
                with contextlib.suppress(FileNotFoundError, IsADirectoryError):
                    os.unlink(os.path.join(self.path, name))

    # ---- atomic writes -------------------------------------------------------------------

    @contextlib.contextmanager
    def _atomic(self, name: str, mode: str, *, manifest: bool = False):
        if self._lock is None:
            raise RuntimeError("OutputFolder must be entered (with ...) before writing")
        if self._complete and not manifest:
            raise RuntimeError(f"{name}: this run is complete ({self.result} is written); "
                               "write the result file last")
        final = os.path.join(self.path, name)
        fd, tmp = tempfile.mkstemp(prefix=f"{_TMP_MARKER}{os.getpid()}-", suffix="-" + name,
                                   dir=self.path)
        self._temps.add(tmp)
        try:
            with os.fdopen(fd, mode, **({} if "b" in mode else dict(newline="",
                                                                      encoding="utf-8"))) as fh:
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(tmp, 0o666 & ~_umask())
            os.replace(tmp, final)
            if not manifest:
                self.written.append(final)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
            self._temps.discard(tmp)
        if not manifest and name == self.result:
            self._write_manifest()

    def _write_manifest(self):
        from ._records import package_version

        names = list(dict.fromkeys(os.path.basename(p) for p in self.written))
        data = dict(complete=True, result=self.result, files=names, pid=os.getpid(),
                    finished=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                    version=package_version())
        with self._atomic(MANIFEST_NAME, "w", manifest=True) as fh:
            fh.write(json.dumps(data, indent=2) + "\n")
        self._complete = True

    def write_text(self, name: str, text: str) -> str:
        """Write `text` (UTF-8) to `name` atomically; returns the file's path."""
        with self._atomic(name, "w") as fh:
            fh.write(text)
        return os.path.join(self.path, name)

    def write_json(self, name: str, data) -> str:
        """Write `data` as indented JSON atomically; non-finite numbers become null."""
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
