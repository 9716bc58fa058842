"""The atomic writer, temporary folders and output locks (pidrobust._files)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

import pytest

from pidrobust._files import atomic_write, output_lock, remove_stale, temporary_dir
from pidrobust.exceptions import ParameterError


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_a_symlink_is_written_through_to_its_target(tmp_path):
    """Writing to a symlink replaces its target's content; the link stays a link."""
    (tmp_path / "real.txt").write_text("old")
    os.symlink("real.txt", tmp_path / "link.txt")
    atomic_write(tmp_path / "link.txt", lambda f: f.write("new"))
    assert (tmp_path / "link.txt").is_symlink()
    assert (tmp_path / "real.txt").read_text() == "new"


@pytest.mark.parametrize("kind", ["fifo", "dir"])
def test_non_regular_files_are_refused(tmp_path, kind):
    """A pipe (as a device would) or a directory is refused with a one-line ParameterError, and stays as it was."""
    path = tmp_path / kind
    os.mkfifo(path) if kind == "fifo" else path.mkdir()  # a private FIFO: never risk a real /dev node
    with pytest.raises(ParameterError, match="directory|not a regular file"):
        atomic_write(path, lambda f: f.write("x"))
    assert not stat.S_ISREG(os.stat(path).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == [kind]


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077])
def test_new_files_and_folders_follow_the_umask(tmp_path, mask):
    """New files get 0666 and temporary folders 0777, less the umask (not 0600 / 0700 always)."""
    old = os.umask(mask)
    try:
        atomic_write(tmp_path / "new.txt", lambda f: f.write("x"))
        folder = temporary_dir(tmp_path / "report")
    finally:
        os.umask(old)
    assert _mode(tmp_path / "new.txt") == 0o666 & ~mask
    assert _mode(folder) == 0o777 & ~mask


def test_a_replaced_file_keeps_its_mode(tmp_path):
    """Rewriting an existing file keeps its permissions."""
    path = tmp_path / "f.txt"
    path.write_text("a")
    os.chmod(path, 0o640)
    atomic_write(path, lambda f: f.write("b"))
    assert _mode(path) == 0o640 and path.read_text() == "b"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_errors_name_the_target_not_the_temporary_file(tmp_path):
    """An unwritable folder gives an OSError whose filename is the target."""
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    with pytest.raises(OSError) as info:
        atomic_write(ro / "x.txt", lambda f: f.write("x"))
    assert info.value.filename == str(ro / "x.txt")


def test_a_failed_write_leaves_no_temporary_file(tmp_path):
    """An exception inside write() leaves the target as it was and no hidden file behind."""
    (tmp_path / "f.txt").write_text("old")

    def boom(f):
        f.write("partial")
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        atomic_write(tmp_path / "f.txt", boom)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.txt"]
    assert (tmp_path / "f.txt").read_text() == "old"


def test_leftovers_of_killed_runs_are_removed(tmp_path):
    """Temporary files and folders of a process that no longer runs are deleted; this process's stay."""
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    (tmp_path / f".report.tmp-{pid}-abc").mkdir()
    (tmp_path / f".out.csv.{pid}-xyz.tmp").write_text("x")
    (tmp_path / f".out.csv.{pid}-backup").write_text("a user's file")  # not one of our names: kept
    mine = temporary_dir(tmp_path / "report")
    remove_stale(tmp_path / "report")
    atomic_write(tmp_path / "out.csv", lambda f: f.write("y"))  # cleans its own name's leftovers
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([mine.name, "out.csv", f".out.csv.{pid}-backup"])


def test_a_second_holder_of_the_output_lock_is_refused(tmp_path):
    """While one process holds the lock of a folder, another is refused with its pid named."""
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from pidrobust._files import output_lock\n"
            f"with output_lock({str(tmp_path / '.lock')!r}):\n    print('held', flush=True); time.sleep(30)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(ParameterError, match=rf"another run \(pid {holder.pid}\)"), output_lock(tmp_path / ".lock"):
            pass
    finally:
        holder.kill()
        holder.wait()
    with output_lock(tmp_path / ".lock"):  # a killed holder's lock is gone with it
        pass


def test_a_full_disk_error_names_the_target(tmp_path):
    """An OSError raised on the hidden temporary file (e.g. a full disk) names the target instead."""

    def full(f):
        raise OSError(28, "No space left on device", f.name)

    with pytest.raises(OSError) as info:
        atomic_write(tmp_path / "x.txt", full)
    assert info.value.filename == str(tmp_path / "x.txt") and info.value.errno == 28
    assert list(tmp_path.iterdir()) == []


def test_dev_stdout_on_a_pipe_is_refused_in_one_line():
    """``/dev/stdout`` (a symlink to a pipe here) is judged by what it points to: refused, not replaced."""
    code = (
        "from pidrobust._files import atomic_write\n"
        "try:\n    atomic_write('/dev/stdout', lambda f: f.write('x'))\n"
        "except Exception as e:\n    import sys; print(type(e).__name__, e, file=sys.stderr)"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.stdout == "" and run.stderr.startswith("ParameterError '/dev/stdout' is not a regular file")
