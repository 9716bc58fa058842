"""Files written safely: the one atomic writer every module uses, temporary folders, output locks.

- `atomic_write` writes a temporary file beside the target and renames it over the target:
  a symlink is written through (its target is replaced, the link stays), a directory, device or
  other non-regular file is refused, the new file gets the target's mode (a new one: 0666 less the
  umask), and errors name the target, never the hidden temporary file. Text is UTF-8 whatever
  the locale (``LC_ALL=C`` without UTF-8 mode would otherwise refuse a "—" in a report).
- `temporary_dir` makes a hidden sibling folder named after this process, with the
  umask's permissions; `remove_stale` deletes those of processes that no longer run (a
  run killed by SIGKILL cannot clean up after itself; the next one does).
- `write_folder` fills a whole output folder the same way: built beside it, then swapped in.
- `output_lock` keeps two runs from writing into one output at the same time; `lock_path` is
  where the lock of an output lives (every command's ``--out`` takes it).
- `check_output` checks an output path before any work, creating nothing: a result is
  never computed only to be thrown away by a path that cannot be written.
- `content_key` is the one rule by which a cache of something read from a file is keyed: the
  file's content now, never its name alone (a file edited, truncated or deleted since is read again).
- `file_digest` is the SHA-256 of a file's bytes now (the sweep's record of the files it names).
- `input_file` checks a file to read: neither a directory nor missing (one message for each).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path

from pidrobust.exceptions import ParameterError

__all__ = [
    "atomic_write",
    "check_output",
    "content_key",
    "file_digest",
    "lock_path",
    "output_lock",
    "remove_stale",
    "temporary_dir",
    "umask",
    "write_folder",
]


def umask() -> int:
    """This process's umask (read without changing it where Linux allows)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text(encoding="utf-8", errors="replace").splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _target(path: Path) -> Path:
    """The file a write to ``path`` must replace: a symlink's final target; refuses non-regular files."""
    try:
        mode = os.stat(path).st_mode  # follows symlinks: /dev/stdout is judged by what it points to
    except (FileNotFoundError, NotADirectoryError):
        mode = None
    if mode is not None and not stat.S_ISREG(mode):
        kind = "a directory" if stat.S_ISDIR(mode) else "not a regular file (a device, pipe or socket)"
        raise ParameterError(f"{str(path)!r} is {kind}; give a file name to write")
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def check_output(path: str | os.PathLike, *, folder: bool = False, option: str = "--out", example: str = "out") -> Path:
    """Check, before any work and creating nothing, that ``path`` can be written: a file
    (``folder`` False, written by `atomic_write`) or a folder to create or fill.
    ``example``: a file name the message suggests inside a directory given for a file.

    The path itself must not be of the other kind (a directory given for a file, a file for a
    folder, a device); the nearest existing ancestor must be a folder (not a file: ``FILE/x.npz``)
    that this process may write into. ``option`` names the argument in the message.

    Returns:
        ``path`` as a Path.

    Raises:
        ParameterError: the first problem, naming the path, why, and what to give instead.
    """
    path = Path(path)
    if str(path) == "":
        raise ParameterError(f"{option} is empty; give a {'folder' if folder else 'file'} name")
    try:
        mode = os.stat(path).st_mode  # follows a symlink: the target is what gets written
    except (FileNotFoundError, NotADirectoryError):
        mode = None
    except OSError as exc:
        raise ParameterError(f"{option} {str(path)!r} cannot be used: {exc.strerror or exc}") from None
    if mode is not None:
        if folder and not stat.S_ISDIR(mode):
            raise ParameterError(f"{option} {str(path)!r} is a file; give a folder (a new or an existing one)")
        if not folder and stat.S_ISDIR(mode):
            raise ParameterError(
                f"{option} {str(path)!r} is a directory; give a file name, e.g. {str(path / example)!r}"
            )
        if not folder and not stat.S_ISREG(mode):
            raise ParameterError(
                f"{option} {str(path)!r} is not a regular file (a device, pipe or socket); give a file name"
            )
    target = Path(os.path.realpath(path)) if mode is not None and not folder else path.absolute()
    ancestor = target if folder and mode is not None else target.parent
    while not os.path.lexists(ancestor) and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    real = Path(os.path.realpath(ancestor))
    if not real.is_dir():
        raise ParameterError(
            f"{option} {str(path)!r} cannot be created: {str(ancestor)!r} is a file, not a folder; "
            "give a path in a folder"
        )
    if not os.access(real, os.W_OK | os.X_OK):
        raise ParameterError(f"{option} {str(path)!r} cannot be written: folder {str(real)!r} is not writable")
    return path


def input_file(path: str | os.PathLike, what: str, give: str, error: type[Exception] = ParameterError) -> Path:
    """``path`` as a Path, a file to read: ``error`` (a ParameterError by default) naming ``what`` it
    is (``"result file"``) when it is a directory (then what to ``give`` instead) or does not exist."""
    path = Path(path)
    if path.is_dir():
        raise error(f"{what} {str(path)!r} is a directory; give {give}")
    if not path.is_file():
        raise error(f"{what} {str(path)!r} does not exist")
    return path


def file_digest(path: str | os.PathLike) -> str:
    """The SHA-256 (hex) of the bytes ``path`` holds now.

    Raises:
        OSError: the file cannot be read.
    """
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def content_key(source) -> tuple:
    """The key of a cache of something read from ``source``, read now: what the file holds, not
    its name.

    A string naming an existing regular file gives ``(source, absolute path, SHA-256 of its
    bytes)`` (the digest None when it cannot be read: the loader then says why); anything else
    (URDF text, a registry or example-robot-data name, whose files are installed package data, a
    path that no longer exists) gives ``(source,)``. The absolute path is part of the key: the
    same name in another working folder is another file (with other meshes beside it). A file
    edited, truncated or deleted between two calls gives a new key, so the cache reads it again
    (an error is never cached). The whole file is hashed every time rather than trusting its
    size and mtime, which an edit within the file system's time resolution leaves unchanged. For
    UR5's 12.6 kB URDF it costs 1/40 to 1/30 of a load whose text caches are warm and about 1/60 of
    a cold one (measured in one process: 60-210 us against 2-8.6 ms warm and 13.6 ms cold; a bare
    stat takes 3-7 us).
    """
    if not isinstance(source, str | os.PathLike) or (isinstance(source, str) and source.lstrip().startswith("<")):
        return (source,)
    try:
        if not stat.S_ISREG(os.stat(source).st_mode):  # a folder, or a pipe that a read would block on
            return (source,)
        digest = file_digest(source)
    except (FileNotFoundError, NotADirectoryError):
        return (source,)
    except (OSError, ValueError):  # unreadable (the loader says why), a name too long
        digest = None
    return (os.fspath(source), os.path.abspath(source), digest)


def atomic_write(path: str | os.PathLike, write, binary: bool = False) -> None:
    """Call ``write(file)`` on a temporary file beside ``path``, then rename it over ``path``.

    A crash or an exception leaves ``path`` as it was. A symlink is written through to its
    target; the file keeps the mode of the file it replaces (new files: 0666 less the umask).

    Raises:
        ParameterError: ``path`` is a directory, a device or another non-regular file.
        OSError: the folder cannot be created or written (``filename`` is ``path``).
    """
    path = _target(Path(path))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale(path)
        mode = stat.S_IMODE(path.stat().st_mode) if path.exists() else 0o666 & ~umask()
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}-", suffix=".tmp")
    except OSError as exc:
        if exc.errno in (errno.EEXIST, errno.ENOTDIR):  # a file where a folder must be: say which
            check_output(path, option="the file")
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    try:
        os.fchmod(fd, mode)
        text = {} if binary else {"encoding": "utf-8", "newline": ""}  # UTF-8 whatever the locale
        with os.fdopen(fd, "wb" if binary else "w", **text) as f:
            write(f)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename in (None, tmp, fd):  # the hidden file: name the target
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise


def temporary_dir(beside: str | os.PathLike, kind: str = "tmp") -> Path:
    """A new hidden folder beside ``beside``, ``.<name>.<kind>-<pid>-<random>``, with mode 0777
    less the umask (``tempfile.mkdtemp`` alone gives 0700)."""
    beside = Path(beside)
    folder = Path(tempfile.mkdtemp(prefix=f".{beside.name}.{kind}-{os.getpid()}-", dir=beside.parent))
    os.chmod(folder, 0o777 & ~umask())
    return folder


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(beside: str | os.PathLike) -> list[Path]:
    """Delete the temporary files and folders left beside ``beside`` by runs that were killed
    (those of `atomic_write` and `temporary_dir` whose process no longer runs)."""
    beside = Path(beside)
    # only our own names: .NAME.tmp-PID-xxxx / .NAME.old-PID-xxxx (folders), .NAME.PID-xxxx.tmp (files)
    pattern = re.compile(rf"^\.{re.escape(beside.name)}\.(?:(?:tmp|old)-(\d+)-[^/]+|(\d+)-[^/]+\.tmp)$")
    removed = []
    with contextlib.suppress(OSError):
        for entry in beside.parent.iterdir():
            m = pattern.match(entry.name)
            pid = int(m.group(1) or m.group(2)) if m else None
            if pid is not None and pid != os.getpid() and not _running(pid):
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry, ignore_errors=True)
                else:
                    with contextlib.suppress(OSError):
                        entry.unlink()
                removed.append(entry)
    return removed


def lock_path(output: str | os.PathLike) -> Path:
    """The lock file of an output file or folder: ``.NAME.lock`` beside it (outside a folder that
    is replaced whole). Every command's ``--out`` is locked through it (`output_lock`)."""
    output = Path(os.path.abspath(output))
    return output.parent / f".{output.name}.lock"


@contextlib.contextmanager
def output_lock(lock_path: str | os.PathLike):
    """Hold an exclusive lock on ``lock_path`` (created if needed) for the ``with`` block; the
    file is removed when the block ends.

    The lock is the kernel's (``flock``): it goes away with the process, even one killed by
    SIGKILL, so a stale lock file never blocks the next run. A file removed by the holder before
    it let go is not trusted: the lock is taken again on the file now at ``lock_path``.

    Raises:
        ParameterError: another process holds the lock (it names that process).
    """
    lock_path = Path(lock_path)
    while True:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            raise ParameterError(
                f"another run (pid {holder}) is writing to {str(lock_path.parent)!r}; wait for it or choose another --out"
            ) from None
        try:
            current = os.stat(lock_path)
        except FileNotFoundError:
            current = None
        if current is not None and os.path.samestat(current, os.fstat(fd)):
            break
        os.close(fd)  # the previous holder removed this file as it let go: lock the one there now
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield lock_path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock_path)  # while still held: a waiting run then locks a new file
        os.close(fd)


def write_folder(out: str | os.PathLike, write) -> Path:
    """Fill the folder ``out`` atomically: ``write(tmp)`` fills a sibling temporary folder, which then
    replaces ``out`` (an earlier ``out`` is swapped out and removed). An interrupted or failing
    ``write`` leaves ``out`` as it was and nothing else behind; what a killed run left is removed
    first (`remove_stale`). Returns ``out``'s absolute path."""
    out = Path(out).absolute()
    out.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(out)
    tmp = temporary_dir(out, "tmp")
    old = None
    try:
        write(tmp)
        if out.exists():
            old = temporary_dir(out, "old")
            os.rmdir(old)
            os.replace(out, old)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and old.exists() and not out.exists():
            os.replace(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return out
