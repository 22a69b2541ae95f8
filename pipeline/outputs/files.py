"""Every file the CLI writes (``report --out``, ``plot --out``, ``view`` .rrd, ``sql --out``).

One rule for all of them, so that "one line, exit 2, nothing written" holds everywhere:

* :func:`check_target` refuses, before any work, a target that exists and is not a regular
  file (a directory, a device such as ``/dev/full``, a fifo, a socket), a symbolic link (even
  to a regular file: replacing it would either break the link or write somewhere the user
  did not name, so acclab refuses rather than guess), a parent directory that is missing or
  is not a directory, and a parent where no file can be created (the check creates and
  removes a temporary file there, which also catches read-only file systems as root).
* :func:`atomic_target` yields a temporary path in the same directory (``.<name>.<random>.tmp``);
  when the block succeeds the file is fsynced and renamed over the target with
  ``os.replace`` (atomic on POSIX), and the directory is fsynced; on any failure, the
  interrupt of a signal included, the temporary file is removed. A reader never sees a
  half-written target and nothing named ``.partial`` is ever left behind.

* Nothing but the store writes into the store: :func:`protect` names a data directory's
  store (the CLI does it for ``--data-dir``, ``acclab.Store`` for its directory) and every
  check here refuses a target that resolves, after symbolic links, inside a protected store
  (``--out <data>/store/<batch>/events.parquet`` or ``<data>/store/studies/x.json``).

An existing regular file is replaced (the user named it).
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

from pipeline.errors import AcclabError

_PROTECTED: set[Path] = set()


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def protect(store_dir: Path | str) -> None:
    """Refuse, from now on in this process, every output inside ``store_dir`` (a store)."""
    _PROTECTED.add(Path(os.path.realpath(Path(store_dir).expanduser().absolute())))


def refuse_store(path: Path | str, what: str = "output") -> None:
    """One line when ``path`` resolves (symbolic links followed) inside a protected store."""
    real = Path(os.path.realpath(Path(path).expanduser().absolute()))
    for root in _PROTECTED:
        if real == root or root in real.parents:
            raise AcclabError(
                f"{what} {path} is inside the store {root}: only acclab's store writes there "
                "(name a file outside it)"
            )


def check_target(path: Path | str, what: str = "output") -> Path:
    """The absolute target path if acclab may write it (see the module docstring)."""
    target = Path(path).expanduser()
    target = target if target.is_absolute() else Path.cwd() / target
    refuse_store(target, what)
    try:
        st = os.lstat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise AcclabError(f"cannot write {what} {target}: {_reason(exc)}") from None
    if st is not None:
        if stat.S_ISLNK(st.st_mode):
            raise AcclabError(f"{what} {target} is a symbolic link: name the file itself")
        if stat.S_ISDIR(st.st_mode):
            raise AcclabError(f"{what} {target} is a directory: name a file")
        if not stat.S_ISREG(st.st_mode):
            raise AcclabError(f"{what} {target} exists and is not a regular file")
    parent = target.parent
    if not parent.exists():
        raise AcclabError(f"directory {parent} does not exist (for {what} {target.name})")
    if not parent.is_dir():
        raise AcclabError(f"{parent} is not a directory (for {what} {target.name})")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
    except OSError as exc:
        raise AcclabError(f"cannot write {what} in {parent}: {_reason(exc)}") from None
    os.close(fd)
    os.unlink(probe)
    return target


def check_directory(path: Path | str, what: str = "output directory") -> Path:
    """An output directory (``plot --out DIR``): created when missing along with its
    parents, refused when it is a file, a symlink or not writable."""
    folder = Path(path).expanduser()
    folder = folder if folder.is_absolute() else Path.cwd() / folder
    refuse_store(folder, what)
    if folder.is_symlink():
        raise AcclabError(f"{what} {folder} is a symbolic link: name the directory itself")
    if folder.exists() and not folder.is_dir():
        raise AcclabError(f"{what} {folder} exists and is not a directory")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise AcclabError(f"cannot create {what} {folder}: {_reason(exc)}") from None
    check_target(folder / ".acclab-probe", what)
    return folder


def probe_directory(folder: Path, what: str = "directory") -> None:
    """One line unless a file can be created (and is removed again) in ``folder``; unlike
    :func:`check_target` this may probe inside a store (the store's own writers use it)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".acclab-probe.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise AcclabError(f"cannot write {what} in {folder}: {_reason(exc)}") from None
    os.close(fd)
    os.unlink(probe)


def _mode_for(target: Path) -> int:
    """The mode of the file being replaced, else 0666 less the umask (as open() would).
    Reading the umask means setting it for an instant: acclab writes from one thread."""
    with contextlib.suppress(OSError):
        return stat.S_IMODE(os.stat(target).st_mode)
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_target(path: Path | str, what: str = "output") -> Iterator[Path]:
    """Write to the yielded temporary path; it becomes ``path`` when the block succeeds."""
    target = check_target(path, what)
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise AcclabError(f"cannot write {what} in {target.parent}: {_reason(exc)}") from None
    os.close(fd)
    tmp = Path(name)
    try:
        os.chmod(tmp, _mode_for(target))  # mkstemp makes 0600; a new output gets 0666 - umask
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        check_target(target, what)  # it may have changed while we wrote
        os.replace(tmp, target)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise AcclabError(f"cannot write {what} {target}: {_reason(exc)}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(target.parent)


def write_bytes(path: Path | str, data: bytes, what: str = "output") -> Path:
    with atomic_target(path, what) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: Path | str, text: str, what: str = "output") -> Path:
    return write_bytes(path, text.encode("utf-8"), what)
