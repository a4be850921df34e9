"""One progress bar for the whole library: a live ``tqdm.auto`` bar where someone watches,
plain text lines where the output is saved.

A notebook run by papermill keeps its outputs; a ``tqdm`` widget saved there reads
"0%| | 0/1000" for ever in any static viewer. So the library's modules import
:func:`tqdm` from here instead of from ``tqdm.auto``: it returns the ``tqdm.auto`` bar
in JupyterLab and in a terminal, and a :class:`TextProgress` (a line now and then and a
final summary line, ``ensemble: 1000/1000 member in 31 s``) when

- the environment variable ``AOCS_PROGRESS`` is ``"text"`` -- the papermill runner
  (:func:`aocs_lib.report.runner.run_notebook`) sets it, and the kernel inherits it;
- or no one is watching: no Jupyter kernel and standard error not a terminal (a log
  file, CI).

``AOCS_PROGRESS="bar"`` forces the live bar, ``"off"`` silences both. A line written
while a bar runs with a known total ends with the time left at the rate so far
(``about 240 s left``). Where ``AOCS_PROGRESS_ECHO`` names a file, every text line is
also appended there: the papermill runner follows that file and prints the lines as they
come, so that ``make reproduce`` shows a long notebook's progress live, not only at its end.
"""

from __future__ import annotations

import os
import sys
import time

__all__ = ["ECHO_ENV", "ENV", "TextProgress", "mode", "tqdm"]

#: the environment variable that chooses the form ("bar", "text", "off")
ENV = "AOCS_PROGRESS"
#: the environment variable naming a file every text line is appended to as well
ECHO_ENV = "AOCS_PROGRESS_ECHO"
#: seconds between two intermediate lines of the text form
TEXT_INTERVAL_S = 30.0


def _in_kernel() -> bool:
    shell = sys.modules.get("IPython")
    try:
        ip = shell.get_ipython() if shell is not None else None
    except Exception:  # noqa: BLE001 - any failure means: not a kernel
        return False
    return ip is not None and "IPKernelApp" in getattr(ip, "config", {})


def mode() -> str:
    """``"bar"``, ``"text"`` or ``"off"``: what :func:`tqdm` shows now."""
    value = os.environ.get(ENV, "").strip().lower()
    if value in ("bar", "text", "off"):
        return value
    if _in_kernel():
        return "bar"
    try:
        return "bar" if sys.stderr.isatty() else "text"
    except (AttributeError, ValueError):
        return "text"


class TextProgress:
    """The parts of the ``tqdm`` interface the library uses, written as plain lines.

    One line at most every :data:`TEXT_INTERVAL_S` seconds while running, and one when
    closed: ``desc: n/total unit in t s (rate unit/s), postfix``. Nothing for a
    disabled bar.
    """

    def __init__(
        self,
        iterable=None,
        desc: str = "",
        total=None,
        initial: int = 0,
        unit: str = "it",
        disable: bool = False,
        file=None,
        **_ignored,
    ):
        self.iterable = iterable
        if total is None and iterable is not None and hasattr(iterable, "__len__"):
            total = len(iterable)
        self.desc, self.total, self.unit, self.disable = desc, total, unit, disable
        self.n = self.initial = int(initial)
        self.postfix = ""
        self._file = file
        self._t0 = self._last = time.perf_counter()
        self._closed = False

    def __iter__(self):
        try:
            for item in self.iterable:
                yield item
                self.update(1)
        finally:
            self.close()

    def __len__(self):
        return int(self.total or 0)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def _line(self, final: bool) -> str:
        elapsed = time.perf_counter() - self._t0
        done = self.n - self.initial
        total = f"/{self.total}" if self.total is not None else ""
        rate = f" ({done / elapsed:.3g} {self.unit}/s)" if elapsed > 0 and done else ""
        head = f"{self.desc}: " if self.desc else ""
        resumed = f", resumed at {self.initial}" if self.initial else ""
        state = "" if final else " so far"
        post = f", {self.postfix}" if self.postfix else ""
        left = ""
        if not final and self.total and done > 0 and self.n < self.total:
            # at the rate so far: (total - n) / (done / elapsed)
            left = f", about {(self.total - self.n) * elapsed / done:.0f} s left"
        return (f"{head}{self.n}{total} {self.unit}{state} in {elapsed:.0f} s{rate}{resumed}"
                f"{post}{left}")

    def _write(self, text: str) -> None:
        print(text, file=self._file or sys.stdout, flush=True)
        echo = os.environ.get(ECHO_ENV)
        if echo:
            try:
                with open(echo, "a", encoding="utf-8") as f:  # one line, appended whole
                    f.write(text + "\n")
            except OSError:
                pass  # the echo is a convenience: a run never fails for it

    def update(self, n: int = 1) -> None:
        if self.disable:
            return
        self.n += int(n)
        now = time.perf_counter()
        if now - self._last >= TEXT_INTERVAL_S and not (self.total and self.n >= self.total):
            self._last = now
            self._write(self._line(final=False))

    def set_postfix(self, ordered_dict=None, refresh: bool = True, **kwargs) -> None:
        items = dict(ordered_dict or {}, **kwargs)
        self.postfix = ", ".join(f"{k}={v}" for k, v in items.items())

    def set_description(self, desc: str = "", refresh: bool = True) -> None:
        self.desc = desc

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        if self._closed or self.disable:
            self._closed = True
            return
        self._closed = True
        self._write(self._line(final=True))


def tqdm(iterable=None, *args, **kwargs):
    """A progress bar: ``tqdm.auto.tqdm`` live, :class:`TextProgress` when saved
    (see the module docstring); takes ``tqdm``'s arguments."""
    m = mode()
    if m == "off":
        kwargs["disable"] = True
    if m == "bar":
        from tqdm.auto import tqdm as _tqdm

        return _tqdm(iterable, *args, **kwargs)
    if args:
        kwargs.setdefault("desc", args[0])
    return TextProgress(iterable, **kwargs)
