"""Result folders: one run at a time, atomic files with the umask's mode, no temp files left."""

import os
import signal
import stat
import subprocess
import sys
import textwrap
import time

import pytest

import ascent_jax as aj
from ascent_jax.cli import main as cli_main

HOLD = textwrap.dedent("""
    import sys, time
    import ascent_jax as aj
    with aj.io.OutputFolder(sys.argv[1]) as out:
        print("held", flush=True)
        if len(sys.argv) > 2:
            # Write a large file slowly, to be interrupted in the middle.
            with out.open("big.bin") as fh:
                for _ in range(10_000):
                    fh.write(b"x" * 100_000)
                    time.sleep(0.001)
        time.sleep(60)
""")


def results(folder):
    """The files of a result folder, without the project's own lock, manifest and temps."""
    return sorted(n for n in os.listdir(folder) if not n.startswith(".ascent_jax"))


def temps(folder):
    return [n for n in os.listdir(folder) if n.startswith(".ascent_jax-tmp-")]


def hold(folder, *extra):
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(folder), *extra],
                         stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "held"
    return p


def test_a_second_run_into_a_held_folder_refuses_at_once(tmp_path, capsys):
    p = hold(tmp_path)
    try:
        t0 = time.perf_counter()
        rc = cli_main(["sweep", "--stage1", "1D", "--stage2", "2B", "--stage3", "3C",
                       "--coast1", "0", "--out", str(tmp_path), "--quiet"])
        elapsed = time.perf_counter() - t0
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and str(tmp_path) in err[0] and "in use" in err[0]
        assert elapsed < 3.0  # refused before any compilation
        assert not (tmp_path / "sweep.csv").exists()
    finally:
        p.kill()
        p.wait()


def test_in_process_second_holder_refuses(tmp_path):
    with aj.io.OutputFolder(tmp_path):
        with pytest.raises(aj.io.FolderInUse, match="in use"):
            with aj.io.OutputFolder(tmp_path):
                pass
    with aj.io.OutputFolder(tmp_path) as out:  # free again after the first run
        out.write_text("a.txt", "ok")
    assert results(tmp_path) == ["a.txt"]


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_files_get_the_mode_of_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        with aj.io.OutputFolder(tmp_path) as out:
            out.write_csv("t.csv", ["a"], [[1]])
            with out.open("f.png") as fh:
                fh.write(b"png")
    finally:
        os.umask(old)
    for name in ("t.csv", "f.png"):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == mode


def test_an_error_while_writing_leaves_no_file_and_no_temp(tmp_path):
    def rows():
        yield [1]
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        with aj.io.OutputFolder(tmp_path) as out:
            out.write_text("done.txt", "kept")
            out.write_csv("partial.csv", ["a"], rows())
    assert results(tmp_path) == ["done.txt"] and not aj.io.run_complete(tmp_path)


def test_sigterm_removes_the_temp_file(tmp_path):
    p = hold(tmp_path, "big")
    time.sleep(0.5)
    assert temps(tmp_path)
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=30) == 128 + signal.SIGTERM
    assert results(tmp_path) == [] and not temps(tmp_path)


def test_a_temp_file_left_by_sigkill_is_removed_by_the_next_run(tmp_path):
    p = hold(tmp_path, "big")
    time.sleep(0.5)
    p.kill()
    p.wait()
    assert temps(tmp_path)
    with aj.io.OutputFolder(tmp_path) as out:
        out.write_text("x.txt", "x")
    assert results(tmp_path) == ["x.txt"] and not temps(tmp_path)


@pytest.mark.parametrize("folder", ["/proc/ascent_jax_out", "/dev/null/sub"])
def test_an_unwritable_out_is_one_line_before_any_work(folder, capsys):
    t0 = time.perf_counter()
    rc = cli_main(["sweep", "--out", folder, "--quiet"])
    assert rc == 2 and time.perf_counter() - t0 < 3.0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0]


# That a command writes its result file last, with the manifest: in
# tests/test_monte_carlo.py::test_cli_writes_samples_summary_and_figures (one compiled run).


# ---- issue 21 ------------------------------------------------------------------------------

OUTPUT_MODULE = os.path.join(os.path.dirname(aj.__file__), "io", "_output.py")

# Loads the module by its path, so that the loop starts in milliseconds (no JAX import).
RACE = textwrap.dedent("""
    import importlib.util, os, sys, time
    spec = importlib.util.spec_from_file_location("output_under_test", sys.argv[1])
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    folder, start, stop = sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    marker = os.path.join(folder, "holder")
    while time.time() < start:
        time.sleep(0.001)
    held = overlaps = 0
    while time.time() < stop:
        try:
            with mod.OutputFolder(folder):
                held += 1
                try:
                    fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
                except FileExistsError:
                    overlaps += 1
                    continue
                os.close(fd)
                time.sleep(0.0002)
                os.unlink(marker)
        except mod.FolderInUse:
            pass
    print(held, overlaps)
""")


def race(folder, module=OUTPUT_MODULE, processes=3, seconds=2.0):
    """(times held, times a second holder was inside at once) over `processes` loops."""
    start = time.time() + 1.0
    procs = [subprocess.Popen([sys.executable, "-c", RACE, module, str(folder), str(start),
                               str(start + seconds)], stdout=subprocess.PIPE, text=True)
             for _ in range(processes)]
    counts = [tuple(map(int, p.communicate(timeout=60)[0].split())) for p in procs]
    return sum(c[0] for c in counts), sum(c[1] for c in counts)


def test_two_holders_never_overlap(tmp_path):
    # Guards issue 21 item 1: the lock file was deleted before the lock was released.
    held, overlaps = race(tmp_path)
    assert held > 100 and overlaps == 0
    assert (tmp_path / ".ascent_jax.lock").exists()  # never deleted


def test_a_lock_on_a_removed_folder_is_not_a_hold(tmp_path, monkeypatch):
    # A run that made its folder and wrote nothing removes the folder and its lock file. A
    # second run that opened the old lock file just before it went must not count its lock:
    # a third run locks the new file in the new folder, and only one of the two may hold it.
    import fcntl

    from ascent_jax.io import _output

    folder = tmp_path / "new"
    first = _output.OutputFolder(folder)
    first.__enter__()
    second = _output.OutputFolder(folder)
    real, order = fcntl.flock, {}

    def flock(fd, op):
        if op & fcntl.LOCK_EX and not order:
            order["third"] = None
            first.__exit__(None, None, None)  # unlinks the lock file, removes the folder
            order["third"] = _output.OutputFolder(folder).__enter__()
        return real(fd, op)

    monkeypatch.setattr(_output.fcntl, "flock", flock)
    with pytest.raises(aj.io.FolderInUse, match=f"pid {os.getpid()}"):
        second.__enter__()
    monkeypatch.setattr(_output.fcntl, "flock", real)
    assert second._lock is None and order["third"]._lock is not None
    order["third"].__exit__(None, None, None)


def test_a_holder_that_removed_its_folder_leaves_the_next_run_a_new_one(tmp_path, monkeypatch):
    # The folder goes between a run's construction and its lock: the run makes it again.
    from ascent_jax.io import _output

    folder = tmp_path / "new"
    first = _output.OutputFolder(folder)
    second = _output.OutputFolder(folder)
    with first:
        pass  # wrote nothing: the folder goes
    assert not folder.exists()
    with second as out:
        out.write_text("a.txt", "a")
    assert (folder / "a.txt").read_text() == "a"


KILLED_RERUN = textwrap.dedent("""
    import signal, sys, time
    import importlib.util
    # A child of a background job starts with SIGINT ignored, and Python then keeps it so.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    spec = importlib.util.spec_from_file_location("output_under_test", sys.argv[1])
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with mod.OutputFolder(sys.argv[2], result="summary.json") as out:
        out.write_csv("samples.csv", ["i"], [[i] for i in range(60000)])
        print("replaced", flush=True)
        time.sleep(60)
        out.write_json("summary.json", {"n": 60000})
""")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_rerun_is_never_complete(tmp_path, sig):
    # Guards issue 21 item 2: an old summary.json stayed beside a new run's samples.csv.
    with aj.io.OutputFolder(tmp_path, result="summary.json") as out:
        out.write_csv("samples.csv", ["i"], [[i] for i in range(8)])
        out.write_json("summary.json", {"n": 8})
    assert aj.io.run_complete(tmp_path)
    assert aj.io.read_manifest(tmp_path)["files"] == ["samples.csv", "summary.json"]
    p = subprocess.Popen([sys.executable, "-c", KILLED_RERUN, OUTPUT_MODULE, str(tmp_path)],
                         stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "replaced"
    p.send_signal(sig)
    p.wait(timeout=30)
    assert len((tmp_path / "samples.csv").read_text().splitlines()) == 60001
    assert not (tmp_path / "summary.json").exists()
    assert not aj.io.run_complete(tmp_path) and aj.io.read_manifest(tmp_path) is None


def test_a_new_run_removes_the_old_marks_before_writing(tmp_path):
    # Guards issue 21 item 2: the old completion marks go as soon as the folder is held.
    with aj.io.OutputFolder(tmp_path, result="r.json") as out:
        out.write_json("r.json", {})
    with aj.io.OutputFolder(tmp_path, result="r.json"):
        assert not (tmp_path / "r.json").exists() and not aj.io.run_complete(tmp_path)
    assert not aj.io.run_complete(tmp_path)  # ended without its result: not complete
    with aj.io.OutputFolder(tmp_path) as out:  # no result file: complete at a clean end
        out.write_text("a.txt", "a")
        assert not aj.io.run_complete(tmp_path)
    assert aj.io.run_complete(tmp_path)


def test_nothing_is_written_after_the_result_file(tmp_path):
    # Guards issue 21 item 2: the result file is the last one, so the manifest is true.
    with aj.io.OutputFolder(tmp_path, result="r.json") as out:
        out.write_json("r.json", {})
        with pytest.raises(RuntimeError, match="result file last"):
            out.write_text("late.txt", "x")
    assert results(tmp_path) == ["r.json"] and aj.io.run_complete(tmp_path)


def test_every_command_and_experiment_names_its_result_file():
    # Guards issue 21 item 2: every writer of a result folder uses the completion mark.
    import ast
    import pathlib

    root = pathlib.Path(aj.__file__).parent
    sources = [*(root / "cli").glob("*.py"), *(root.parent / "experiments").glob("*.py")]
    calls = 0
    for path in sources:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(
                    node.func, "id", None)) == "OutputFolder":
                calls += 1
                assert any(k.arg == "result" for k in node.keywords), path
    assert calls >= 8


def test_a_users_tmp_files_are_kept(tmp_path):
    # Guards issue 21 item 19: only the project's own temporary files are removed.
    for name in (".tmp-mine", ".tmp-1234-notes.txt", ".ascent_jax-tmp-notes"):
        (tmp_path / name).write_text("user")
    (tmp_path / ".ascent_jax-tmp-99999-abc_123-x.csv").write_text("left by a killed run")
    with aj.io.OutputFolder(tmp_path) as out:
        out.write_text("x.txt", "x")
    assert sorted(n for n in os.listdir(tmp_path) if "tmp" in n) == [
        ".ascent_jax-tmp-notes", ".tmp-1234-notes.txt", ".tmp-mine"]


def test_a_failed_run_removes_the_folder_it_created(tmp_path):
    # Guards the soft finding of issue 21: a failed run left an empty --out folder behind.
    folder = tmp_path / "a" / "b"
    with pytest.raises(KeyError):
        with aj.io.OutputFolder(folder):
            raise KeyError("boom")
    assert os.listdir(tmp_path) == []
    kept = tmp_path / "kept"
    kept.mkdir()
    with pytest.raises(KeyError):
        with aj.io.OutputFolder(kept):
            raise KeyError("boom")
    assert kept.is_dir()  # not made by the run: stays
