"""Where a notebook writes: the project's ``results/`` and ``reports/figures/``, from any
working folder.

JupyterLab starts a notebook's kernel in ``notebooks/``, papermill in the folder it is
called from; a notebook's default ``results_dir = "results"`` would land in a different
place each time. Every notebook's setup cell therefore calls :func:`output_dirs`, which
resolves a relative folder against the root of the checkout the library is imported
from (the folder holding ``pyproject.toml`` and ``notebooks/``) and, for an installed
wheel without a checkout, against the working folder. The papermill runner injects
absolute folders, so what it passes is used as given.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["PROJECT_ROOT", "output_dirs", "project_root", "resolve"]

_CANDIDATE = Path(__file__).resolve().parents[2]


def project_root() -> Path | None:
    """The checkout the library is imported from, or None (an installed wheel)."""
    if (_CANDIDATE / "pyproject.toml").is_file() and (_CANDIDATE / "notebooks").is_dir():
        return _CANDIDATE
    return None


#: the checkout's root (None for an installed wheel)
PROJECT_ROOT = project_root()


def resolve(path) -> Path:
    """``path`` made absolute: as given when absolute, else against the project root (in
    a checkout) or the working folder."""
    p = Path(path).expanduser()
    if p.is_absolute():
        return p
    return ((PROJECT_ROOT or Path.cwd()) / p).resolve()


def output_dirs(results_dir, figures_dir) -> tuple[Path, Path]:
    """The notebook's ``results_dir`` and ``figures_dir`` resolved (:func:`resolve`) and
    created; returns both as absolute paths.

    Examples
    --------
    In a notebook's setup cell, after the ``parameters`` cell::

        results_dir, figures_dir = output_dirs(results_dir, figures_dir)
    """
    out = resolve(results_dir), resolve(figures_dir)
    for p in out:
        p.mkdir(parents=True, exist_ok=True)
    return out
