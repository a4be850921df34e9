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
renamed ``*.failed.ipynb`` so it is never mistaken for a finished report.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import time
from pathlib import Path

from aocs_lib.progress import ENV as _PROGRESS_ENV

__all__ = ["run_notebook"]


def _dirs_for(output: Path, profile: str):
    root = output.parent
    results = Path("results") / ("quick" if profile == "quick" else "")
    return str(results).rstrip("/"), str(root / "figures")


def run_notebook(notebook, output, *, profile="paper", parameters=None, kernel="python3",
                 cwd=None, results_dir=None, figures_dir=None, log_output=False):
    """Execute ``notebook`` with papermill into ``output``.

    Returns the sidecar record (dict).  Raises ``RuntimeError`` naming the
    notebook and the failing cell when execution fails.
    """
    import papermill as pm

    notebook, output = Path(notebook), Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    res, fig = _dirs_for(output, profile)
    # absolute, so the notebook writes where the caller means whatever its kernel's cwd
    params = {"profile": profile, "results_dir": str(Path(results_dir or res).resolve()),
              "figures_dir": str(Path(figures_dir or fig).resolve())}
    params.update(parameters or {})
    Path(params["results_dir"]).mkdir(parents=True, exist_ok=True)
    Path(params["figures_dir"]).mkdir(parents=True, exist_ok=True)
    failed = output.with_suffix(".failed.ipynb")
    sidecar = output.with_suffix(".run.json")
    for stale in (failed, sidecar):
        stale.unlink(missing_ok=True)
    t0 = time.perf_counter()
    # the kernel inherits it: progress as text lines, never a widget frozen in the output
    before = os.environ.get(_PROGRESS_ENV)
    os.environ[_PROGRESS_ENV] = "text"
    try:
        pm.execute_notebook(
            str(notebook), str(output), parameters=params, kernel_name=kernel,
            cwd=str(cwd) if cwd else None, progress_bar=False, log_output=log_output,
        )
    except pm.PapermillExecutionError as e:
        output.rename(failed) if output.exists() else None
        # an older index must not keep saying "complete"
        (output.parent / "index.html").unlink(missing_ok=True)
        raise RuntimeError(
            f"{notebook}: cell {e.exec_count} failed with {e.ename}: {e.evalue}\n"
            f"partial output kept in {failed}"
        ) from None
    finally:
        if before is None:
            os.environ.pop(_PROGRESS_ENV, None)
        else:
            os.environ[_PROGRESS_ENV] = before
    record = {
        "notebook": str(notebook),
        "output": str(output),
        "profile": profile,
        "parameters": params,
        "wall_s": round(time.perf_counter() - t0, 2),
        "finished": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "status": "ok",
    }
    sidecar.write_text(json.dumps(record, indent=1))
    return record
