"""Results as data (docs/conventions.md §5): provenance attrs, netCDF writing, atomic
files and locks.

Every Dataset the workbench writes goes through :func:`write_netcdf` (netCDF-4 via
h5netcdf, whose HDF5 backend h5py is pinned in the lock) and carries the attrs of
:func:`provenance`. The data shipped with the workbench (scenarios, designs, the papers'
printed values, the BugSat-1 set) lives in the checkout's top-level ``data/``, which the
wheel carries as ``aocs_lib/data`` (``pyproject.toml``); :func:`data_path` finds it in
either, so an installed wheel finds them as a checkout does.

Every file the workbench produces is written atomically (:func:`atomic_path`,
:func:`atomic_write_text`): into a temporary file beside the target, flushed to disk,
then renamed over it, so a reader (or a crash) sees the old file or the new one, never
half of one. A store that a run appends to is held with :func:`exclusive_lock` (see
``docs/reliability.md``).

No file is written through a symbolic link (a shared results folder is writable by
others, who could plant one): the temporary file is created exclusively and without
following links, the rename replaces a link at the target rather than the file it names,
a lock file that is a link is refused (:class:`UnsafePathError`), and a lock is named
after the resolved path of its store, so two names of one store share one lock.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import fcntl
import functools
import hashlib
import importlib.metadata
import importlib.resources
import json
import os
import secrets
import socket
import stat
import subprocess
from pathlib import Path

import numpy as np
import xarray as xr

__all__ = [
    "LockHeldError",
    "UnsafePathError",
    "VALUES_DIGEST",
    "atomic_path",
    "atomic_write_text",
    "data_path",
    "exclusive_lock",
    "git_revision",
    "open_netcdf",
    "provenance",
    "refuse_link",
    "resolved",
    "values_digest",
    "write_netcdf",
]


def data_path(*parts: str) -> Path:
    """Path of a file of the shipped data: ``aocs_lib/data/`` in an installed wheel
    (``importlib.resources``; the build maps the checkout's ``data/`` there), else the
    checkout's top-level ``data/`` (an editable install or ``PYTHONPATH``).

    ``data_path("scenarios", "drobysheva2025.toml")``. The package is installed as
    plain files (no zip), so the resource is a real path that numpy, h5netcdf and
    skyfield can open.
    """
    packaged = Path(str(importlib.resources.files("aocs_lib").joinpath("data")))
    root = packaged if packaged.is_dir() else _CHECKOUT_DATA
    return root.joinpath(*parts)


#: the checkout's data folder, beside the package (data/README.md)
_CHECKOUT_DATA = Path(__file__).resolve().parent.parent / "data"


@functools.lru_cache(maxsize=1)
def git_revision() -> str:
    """Short git revision of the checkout (``"unknown"`` outside git).

    Cached: a swarm calls the simulator hundreds of times and each call records it.
    """
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


#: the distribution name in pyproject.toml, under which the installed version is recorded
DISTRIBUTION = "aocs-workbench"


@functools.lru_cache(maxsize=1)
def package_version() -> str:
    """The installed version of the workbench (pyproject.toml's, read from the package
    metadata), ``"unknown"`` when the source tree runs uninstalled.

    Cached like :func:`git_revision`: reading the metadata costs milliseconds, and every
    ``simulate`` call records it."""
    try:
        return importlib.metadata.version(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def provenance(scenario=None, **extra) -> dict:
    """Provenance attrs of docs/conventions.md §5: package version, git revision, created (UTC), and
    the scenario (JSON, digest, and how an ``"auto"`` step was chosen) when given a
    :class:`~aocs_lib.sim.scenario.Scenario`
    (any other value, e.g. a JSON string, is stored as it is); ``extra`` (seed,
    sampler, ...) is added with non-numeric values as strings, ``None`` values left out.
    """
    attrs = {
        "package": DISTRIBUTION,
        "package_version": package_version(),
        "git_revision": git_revision(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    if hasattr(scenario, "to_json"):
        attrs["scenario"] = scenario.to_json()
        attrs["scenario_digest"] = scenario.digest()
        if getattr(scenario, "step_origin", ""):  # how an "auto" step was chosen
            attrs["step_origin"] = scenario.step_origin
    elif scenario is not None:
        attrs["scenario"] = str(scenario)
    attrs.update(
        {
            k: (v if isinstance(v, (int, float, str)) else str(v))
            for k, v in extra.items()
            if v is not None
        }
    )
    return attrs


def write_netcdf(ds: xr.Dataset, path) -> Path:
    """Write ``ds`` as netCDF-4 with h5netcdf (object and unicode arrays as strings).

    Atomic (:func:`atomic_path`): an existing file is replaced only by a complete one.
    """
    path = Path(path)
    out = ds.copy()
    for name, var in out.variables.items():
        if var.dtype.kind in "OU":
            out[name] = var.astype(str)
    with atomic_path(path) as tmp:
        out.to_netcdf(tmp, engine="h5netcdf", invalid_netcdf=False)
    return path


def open_netcdf(path) -> xr.Dataset:
    """Open a file written by :func:`write_netcdf`."""
    return xr.open_dataset(path, engine="h5netcdf")


#: the attr that holds the checksum of a Dataset's values (:func:`values_digest`)
VALUES_DIGEST = "values_digest"


def values_digest(ds: xr.Dataset, attrs=()) -> str:
    """Checksum (16 hex digits of SHA-256) of every variable's name, dimensions and
    values, and of the attrs named in ``attrs``.

    Canonical, so a Dataset and its netCDF copy agree: numbers hashed as float64
    (booleans and integers included), complex as complex128, times as int64, text as
    JSON. Written into a file's attrs (:data:`VALUES_DIGEST`) and recomputed when it
    is read, it tells damage or an edit from the values as written.
    """
    h = hashlib.sha256()
    for name in sorted(ds.variables, key=str):
        var = ds.variables[name]
        v = np.asarray(var.values)
        h.update(json.dumps([str(name), [str(d) for d in var.dims], list(v.shape)]).encode())
        if v.dtype.kind in "biuf":
            h.update(np.ascontiguousarray(v, dtype="<f8").tobytes())
        elif v.dtype.kind == "c":
            h.update(np.ascontiguousarray(v, dtype="<c16").tobytes())
        elif v.dtype.kind in "mM":
            h.update(np.ascontiguousarray(v.astype("<i8")).tobytes())
        else:
            h.update(json.dumps([str(x) for x in v.ravel()]).encode())
    for key in attrs:
        h.update(json.dumps([key, str(ds.attrs.get(key))]).encode())
    return h.hexdigest()[:16]


# --------------------------------------------------------------------------- atomic files
def _parent_dir(path: Path) -> Path:
    """The folder of ``path``, created if missing; a clear error if a file is in the way."""
    parent = path.parent
    for p in (parent, *parent.parents):
        if p.exists():
            if not p.is_dir():
                raise NotADirectoryError(
                    errno.ENOTDIR, f"cannot write {path}: {p} is a file, not a folder"
                )
            break
    parent.mkdir(parents=True, exist_ok=True)
    return parent


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - a platform without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some file systems refuse; the rename still happened
        pass
    finally:
        os.close(fd)


#: ``open`` flag that refuses a symbolic link as the last component (POSIX)
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


class UnsafePathError(ValueError):
    """A path the workbench would write through is a symbolic link (or not a plain
    file); the message names it and where it points."""


def refuse_link(path, what: str) -> None:
    """Raise :class:`UnsafePathError` if ``path`` is a symbolic link (dangling or not);
    ``what`` says what the path is for and what to do."""
    path = Path(path)
    if path.is_symlink():
        try:
            target = os.readlink(path)
        except OSError:  # pragma: no cover - removed between the two calls
            target = "?"
        dangling = "" if path.exists() else ", which does not exist"
        raise UnsafePathError(
            f"{path} is a symbolic link (to {target}{dangling}); {what}"
        )


def resolved(path) -> Path:
    """``path`` with every link resolved (the folders above it and ``path`` itself)."""
    return Path(os.path.realpath(os.fspath(path)))


@contextlib.contextmanager
def atomic_path(path):
    """Write a file atomically: yield a temporary path beside ``path``, then rename it.

    The body writes the complete file at the yielded path (any writer that takes a
    path: ``to_netcdf``, ``savefig``, ``open``). On success the file is flushed to disk
    and renamed over ``path`` (``os.replace``, atomic on POSIX within one folder); on
    an exception the temporary file is removed and ``path`` is untouched. The
    temporary name starts with ``.`` and ends with ``.tmp``, so no ``*.nc`` /
    ``*.ipynb`` / ``*.json`` glob of a reader picks it up.

    Links: the temporary file is created here, exclusively and without following a
    link (``O_EXCL | O_NOFOLLOW``), so the writer writes into a file of ours; it must
    still be a plain file when the body is done; a link at ``path`` is replaced by the
    file, the file it points to is never written.

    Raises
    ------
    NotADirectoryError
        A file stands where a folder of ``path`` should be (the path named).
    UnsafePathError
        The temporary file was replaced by something else while it was written.
    """
    path = Path(path)
    parent = _parent_dir(path)
    tmp = parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW, 0o666))
        yield tmp
        if not stat.S_ISREG(os.lstat(tmp).st_mode):
            raise UnsafePathError(f"{tmp} was replaced while it was written; {path} kept")
        fd = os.open(tmp, os.O_RDONLY | _NOFOLLOW)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(parent)


def atomic_write_text(path, text: str, encoding: str = "utf-8") -> Path:
    """``Path(path).write_text(text)``, atomically (:func:`atomic_path`)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with os.fdopen(os.open(tmp, os.O_WRONLY | os.O_TRUNC | _NOFOLLOW), "w",
                       encoding=encoding) as f:
            f.write(text)
    return path


# --------------------------------------------------------------------------- locks
class LockHeldError(RuntimeError):
    """Another process holds the lock of a store; the message names it (PID, host)."""


def _lock_record(what: str) -> dict:
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "started": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "what": what,
    }


def _read_record(fd) -> dict:
    try:
        raw = os.pread(fd, 4096, 0).decode("utf-8", "replace")
    except OSError:
        return {}
    if not raw.strip():
        return {}
    try:
        rec = json.loads(raw)
    except ValueError:
        return {"unreadable": raw[:200]}
    return rec if isinstance(rec, dict) else {"unreadable": raw[:200]}


def _holder(rec: dict) -> str:
    if not rec or "unreadable" in rec:
        return "another process (its lock file names none)"
    me = " (this process)" if rec.get("pid") == os.getpid() and _same_host(rec) else ""
    return f"PID {rec.get('pid')}{me} on host {rec.get('host')!r} since {rec.get('started')}"


def _same_host(rec: dict) -> bool:
    return rec.get("host") == socket.gethostname()


def _pid_alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except (OSError, ValueError, TypeError, OverflowError):
        return False
    return True


def _open_lock(lock: Path, target) -> int:
    """Open (or create) a lock file, never through a link, never another file's name."""
    what = (
        f"refusing to use it as the lock of {target} (the lock's record would overwrite "
        "the file it names); remove the link and rerun"
    )
    refuse_link(lock, what)
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NONBLOCK | _NOFOLLOW, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:  # planted between the check and the open
            refuse_link(lock, what)
        raise
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
        os.close(fd)
        kind = "not a plain file" if not stat.S_ISREG(st.st_mode) else (
            f"a file with {st.st_nlink} names (hard links)")
        raise UnsafePathError(f"lock file {lock} is {kind}; {what}")
    return fd


@contextlib.contextmanager
def exclusive_lock(target, what: str = "", warn=None):
    """Hold an exclusive lock on ``target`` (a store) for the duration of the block.

    The lock is a POSIX ``flock`` on ``<target>.lock`` beside it, which records the
    holder's PID, host and start time. A second holder, in this process or another,
    is refused at once with :class:`LockHeldError` naming the holder. The kernel drops
    an ``flock`` when its process dies, so the lock of a killed run (SIGKILL, a crash)
    is taken over; when its file names a process on this host, ``warn`` (default
    :func:`warnings.warn`) says whose lock was recovered. A lock file left by a process
    on *another* host is refused (file locks may not reach across hosts on a shared
    file system); the message says to delete the file once that run is over.

    The lock file is removed on release. It is named after the resolved path of
    ``target`` (two names of one store, through a linked folder, share one lock) and
    opened without following a link: a lock file that is a link, or not a plain file of
    one name, is refused (it could be a file of someone's that the lock's record would
    overwrite).

    Raises
    ------
    LockHeldError
        The store is in use (or its lock names another host).
    UnsafePathError
        The lock file is a symbolic link, or not a plain file with one name.
    """
    import warnings

    warn = warnings.warn if warn is None else warn
    lock = Path(str(resolved(target)) + ".lock")  # one lock for every name of the store
    _parent_dir(lock)
    while True:
        fd = _open_lock(lock, target)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            rec = _read_record(fd)
            os.close(fd)
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            raise LockHeldError(
                f"{target} is in use by {_holder(rec)} (lock file {lock}); wait for that "
                "run to finish, or give this run another store"
            ) from None
        # the holder may have released (and unlinked) the file between our open and flock
        try:
            same = os.lstat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        old = _read_record(fd)
        if old and not _same_host(old) and "unreadable" not in old:
            raise LockHeldError(
                f"{target}: its lock file {lock} names PID {old.get('pid')} on host "
                f"{old.get('host')!r} (since {old.get('started')}), which cannot be checked "
                "from here; if that run is over, delete the lock file and rerun"
            )
        if old:
            state = "still running" if _pid_alive(old.get("pid")) else "no longer running"
            warn(
                f"{target}: recovered the lock left by {_holder(old)} ({state}, no longer "
                "holding it): that run ended without releasing it (killed or crashed)",
                stacklevel=3,
            )
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(_lock_record(what or str(target))).encode(), 0)
        os.fsync(fd)
    except BaseException:
        os.close(fd)
        raise
    try:
        yield lock
    finally:
        try:
            if os.lstat(lock).st_ino == os.fstat(fd).st_ino:
                os.unlink(lock)
        except OSError:
            pass
        os.close(fd)
