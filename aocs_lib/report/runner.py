"""Batch runs of the study notebooks with papermill.

Command line (``python -m aocs_lib``, used by the Makefile)::

    python -m aocs_lib run notebooks/01_nominal.ipynb reports/01_nominal.ipynb --profile paper
    python -m aocs_lib index reports results reports/index.html

``run`` executes one notebook with ``profile``, ``results_dir`` and
``figures_dir`` (made absolute) injected into its ``parameters`` cell, with
``AOCS_PROGRESS=text`` in the kernel's environment (progress as plain lines, see
:mod:`aocs_lib.progress`), and writes a sidecar
``<output>.run.json`` (wall time, status, parameters).  A failing notebook
stops with a message naming the notebook and the cell; its partial output is
kept as ``*.failed.ipynb`` so it is never mistaken for a finished report.

What it never does (``docs/reliability.md``): delete or move a file it did not
write. The notebook executes into a temporary file under ``<output folder>/.partial/``
and is renamed onto ``output`` only when it finished (a failed rerun leaves the
previous report and its sidecar in place, and the newer ``*.failed.ipynb`` beside
them says it failed); ``output`` equal to the source notebook is refused; an
existing ``output``, ``*.failed.ipynb`` or ``*.run.json`` that the workbench did not
write is refused, not overwritten; an ``index.html`` beside the output is removed
after a failure only if :func:`aocs_lib.report.index.build_index` wrote it.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import secrets
import time
from pathlib import Path

from aocs_lib.io import atomic_write_text, refuse_link
from aocs_lib.progress import ECHO_ENV as _ECHO_ENV
from aocs_lib.progress import ENV as _PROGRESS_ENV

__all__ = ["run_notebook"]

#: the folder (under the output's) where a notebook executes before it is renamed
PARTIAL_DIR = ".partial"


def _kernel_manager_class():
    """The kernel manager of a batch run: on POSIX one that talks to its kernel over IPC
    (Unix sockets in the user's Jupyter runtime folder, mode 0700) instead of unencrypted
    TCP on localhost, which any local process can listen to (and which the kernel warns
    about on every run); elsewhere jupyter_client's own."""
    from jupyter_client.manager import KernelManager

    if os.name != "posix":
        return KernelManager
    from jupyter_core.paths import jupyter_runtime_dir
    from traitlets import CaselessStrEnum, default

    class IPCKernelManager(KernelManager):
        transport = CaselessStrEnum(["tcp", "ipc"], default_value="ipc", config=True)

        @default("ip")
        def _ip_default(self):
            # sockets <ip>-1 .. -5, removed by the manager at shutdown; not in the cwd
            folder = Path(jupyter_runtime_dir())
            folder.mkdir(mode=0o700, parents=True, exist_ok=True)
            path = folder / f"aocs-kernel-{secrets.token_hex(6)}-ipc"
            return str(path) if len(str(path)) < 100 else "kernel-ipc"  # AF_UNIX limit

    return IPCKernelManager


def _dirs_for(output: Path, profile: str):
    root = output.parent
    results = Path("results") / ("quick" if profile == "quick" else "")
    return str(results).rstrip("/"), str(root / "figures")


def _read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _executed_by_papermill(path: Path) -> bool:
    nb = _read_json(path)
    return isinstance(nb, dict) and "papermill" in (nb.get("metadata") or {})


def _our_sidecar(path: Path) -> bool:
    rec = _read_json(path)
    return isinstance(rec, dict) and {"notebook", "output", "status"} <= set(rec)


def _refuse_foreign(path: Path, ours, what: str) -> None:
    if path.exists() and not ours(path):
        raise ValueError(
            f"{path} exists and was not written by the workbench ({what}); refusing to "
            "overwrite it: move it away or choose another output"
        )


def _folder(path, what: str) -> Path:
    p = Path(path)
    for q in (p, *p.parents):
        if q.exists():
            if not q.is_dir():
                raise NotADirectoryError(f"{what}: {q} is a file, not a folder")
            break
    p.mkdir(parents=True, exist_ok=True)
    return p


def _check_kernel(kernel: str) -> None:
    from jupyter_client.kernelspec import KernelSpecManager

    specs = KernelSpecManager().find_kernel_specs()
    if kernel not in specs:
        raise ValueError(
            f"kernel {kernel!r} is not installed; installed kernels: {sorted(specs)} "
            "(python3 is the project's environment)"
        )


def _pictures(folder) -> dict[str, int]:
    """The PNGs under ``folder`` (paths relative to it) with their modification times."""
    folder = Path(folder)
    return {
        p.relative_to(folder).as_posix(): p.stat().st_mtime_ns for p in folder.rglob("*.png")
    }


def _remove_our_index(folder: Path) -> None:
    """An older index must not keep saying "complete" -- if it is ours to remove."""
    from aocs_lib.report.index import is_workbench_index

    index = folder / "index.html"
    if index.is_file() and is_workbench_index(index):
        index.unlink()


def run_notebook(notebook, output, *, profile="paper", parameters=None, kernel="python3",
                 cwd=None, results_dir=None, figures_dir=None, log_output=False, echo=None):
    """Execute ``notebook`` with papermill into ``output``.

    ``echo``, a callable taking one string, receives the notebook's progress lines as they
    are written (:data:`aocs_lib.progress.ECHO_ENV`; within about a second), so that a
    caller can show a long run live; they are in the executed notebook either way.

    Returns the sidecar record (dict).

    Raises
    ------
    RuntimeError
        Execution failed: names the notebook and the failing cell (the partial output
        is kept as ``<output stem>.failed.ipynb``).
    ValueError
        An unknown ``profile`` or ``kernel``; ``output`` is the source notebook; an
        existing output, ``.failed.ipynb`` or ``.run.json`` that the workbench did not
        write.
    FileNotFoundError
        ``notebook`` does not exist.
    NotADirectoryError
        A file stands where the output's (or results' or figures') folder should be.
    """
    import papermill as pm

    from aocs_lib.profiles import NAMES

    notebook, output = Path(notebook), Path(output)
    if profile not in NAMES:
        raise ValueError(f"profile = {profile!r}; expected one of {NAMES}")
    if not notebook.is_file():
        raise FileNotFoundError(f"notebook {notebook} not found")
    if output.resolve() == notebook.resolve() or (
        output.exists() and os.path.samefile(output, notebook)
    ):
        raise ValueError(
            f"output {output} is the source notebook {notebook}; give another output "
            "(e.g. reports/<name>.ipynb)"
        )
    if output.suffix != ".ipynb":
        raise ValueError(f"output {output} must end in .ipynb")
    failed = output.with_suffix(".failed.ipynb")
    sidecar = output.with_suffix(".run.json")
    _refuse_foreign(output, _executed_by_papermill, "not an executed notebook")
    _refuse_foreign(failed, _executed_by_papermill, "not an executed notebook")
    _refuse_foreign(sidecar, _our_sidecar, "not a run record")
    _check_kernel(kernel)
    _folder(output.parent, f"cannot write output {output}")
    refuse_link(output.parent / PARTIAL_DIR, "the notebook would execute where it points: "
                "remove the link and rerun")
    partial_dir = _folder(output.parent / PARTIAL_DIR, f"cannot write output {output}")
    res, fig = _dirs_for(output, profile)
    # absolute, so the notebook writes where the caller means whatever its kernel's cwd
    params = {"profile": profile, "results_dir": str(Path(results_dir or res).resolve()),
              "figures_dir": str(Path(figures_dir or fig).resolve())}
    params.update(parameters or {})
    _folder(params["results_dir"], f"results_dir {params['results_dir']}")
    _folder(params["figures_dir"], f"figures_dir {params['figures_dir']}")
    tmp = partial_dir / f"{os.getpid()}-{secrets.token_hex(3)}-{output.name}"
    figures_before = _pictures(params["figures_dir"])
    t0 = time.perf_counter()
    # the kernel inherits it: progress as text lines, never a widget frozen in the output
    before = os.environ.get(_PROGRESS_ENV)
    os.environ[_PROGRESS_ENV] = "text"
    follow = None
    if echo is not None:
        follow = _Follow(tmp.with_name(tmp.name + ".progress"), echo)
        os.environ[_ECHO_ENV] = str(follow.path)
    try:
        try:
            pm.execute_notebook(
                str(notebook), str(tmp), parameters=params, kernel_name=kernel,
                cwd=str(cwd) if cwd else None, progress_bar=False, log_output=log_output,
                kernel_manager_class=_kernel_manager_class(),
            )
        except pm.PapermillExecutionError as e:
            if tmp.exists():
                os.replace(tmp, failed)
            _remove_our_index(output.parent)
            raise RuntimeError(
                f"{notebook}: cell {e.exec_count} failed with {e.ename}: {e.evalue}\n"
                f"partial output kept in {failed}"
            ) from None
        # the old record goes first: an output without its record reads "incomplete"
        sidecar.unlink(missing_ok=True)
        os.replace(tmp, output)
    finally:
        if follow is not None:
            os.environ.pop(_ECHO_ENV, None)
            follow.stop()  # the last lines, then the file (ours) is removed
        with contextlib.suppress(OSError):
            tmp.unlink()  # any other failure (a kernel that died, Ctrl-C): ours to remove
        with contextlib.suppress(OSError):
            partial_dir.rmdir()  # only when empty (another run may be using it)
        if before is None:
            os.environ.pop(_PROGRESS_ENV, None)
        else:
            os.environ[_PROGRESS_ENV] = before
    failed.unlink(missing_ok=True)  # an older failure of this output (checked ours above)
    record = {
        "notebook": str(notebook),
        "output": str(output),
        "profile": profile,
        "parameters": params,
        "wall_s": round(time.perf_counter() - t0, 2),
        "finished": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "status": "ok",
        # the pictures this run wrote: the report states their runs (orbits, members)
        "figures": sorted(
            name for name, stamp in _pictures(params["figures_dir"]).items()
            if figures_before.get(name) != stamp
        ),
    }
    atomic_write_text(sidecar, json.dumps(record, indent=1))
    return record


class _Follow:
    """Pass each whole line appended to ``path`` to ``echo``, from a thread polling it
    every ``interval_s``; :meth:`stop` passes the rest and removes the file."""

    def __init__(self, path: Path, echo, interval_s: float = 1.0):
        import threading

        self.path, self._echo, self._offset, self._tail = Path(path), echo, 0, ""
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(interval_s,), daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            with open(self.path, encoding="utf-8", errors="replace") as f:
                f.seek(self._offset)
                text = f.read()
                self._offset = f.tell()
        except FileNotFoundError:
            return
        *lines, self._tail = (self._tail + text).split("\n")
        for line in lines:
            self._echo(line)

    def _run(self, interval_s: float) -> None:
        while not self._done.wait(interval_s):
            self._read()

    def stop(self) -> None:
        self._done.set()
        self._thread.join()
        self._read()
        with contextlib.suppress(OSError):
            self.path.unlink()
