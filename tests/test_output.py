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
    assert sorted(os.listdir(tmp_path)) == ["a.txt"]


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
    assert sorted(os.listdir(tmp_path)) == ["done.txt"]


def test_sigterm_removes_the_temp_file(tmp_path):
    p = hold(tmp_path, "big")
    time.sleep(0.5)
    assert any(n.startswith(".tmp-") for n in os.listdir(tmp_path))
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=30) == 128 + signal.SIGTERM
    assert os.listdir(tmp_path) == []


def test_a_temp_file_left_by_sigkill_is_removed_by_the_next_run(tmp_path):
    p = hold(tmp_path, "big")
    time.sleep(0.5)
    p.kill()
    p.wait()
    assert any(n.startswith(".tmp-") for n in os.listdir(tmp_path))
    with aj.io.OutputFolder(tmp_path) as out:
        out.write_text("x.txt", "x")
    assert sorted(os.listdir(tmp_path)) == ["x.txt"]


@pytest.mark.parametrize("folder", ["/proc/ascent_jax_out", "/dev/null/sub"])
def test_an_unwritable_out_is_one_line_before_any_work(folder, capsys):
    t0 = time.perf_counter()
    rc = cli_main(["sweep", "--out", folder, "--quiet"])
    assert rc == 2 and time.perf_counter() - t0 < 3.0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0]


def test_the_result_file_is_written_last(tmp_path):
    rc = cli_main(["dispersion", "--out", str(tmp_path), "--n", "40", "--motors", "1D", "2B",
                   "3C", "--quiet"])
    assert rc == 0
    names = sorted(os.listdir(tmp_path), key=lambda n: os.stat(tmp_path / n).st_mtime_ns)
    assert names[-1] == "summary.json"
