"""The two papers the workbench reproduces, each in one module.

A paper's printed numbers, its profiles, its table layouts and the labels of its
tables and figures live in its module and nowhere else; the library it calls knows
no paper.

- :mod:`~aocs_lib.papers.p1` — Drobysheva & Tkachev (2025), magnetically controlled
  6U cubesat: worst attitude accuracy over uncertain parameters.
- :mod:`~aocs_lib.papers.p2` — Belokonov & Lomaka (2023), BugSat-1 rotation from
  sun-sensor telemetry.
"""

from __future__ import annotations

import functools
import json

from aocs_lib.io import data_path

__all__ = ["printed_values"]


@functools.lru_cache(maxsize=1)
def _all() -> dict:
    return json.loads(data_path("reference_values.json").read_text(encoding="utf-8"))


def printed_values(paper: str) -> dict:
    """The values ``paper`` ("P1" or "P2") prints, as transcribed in
    ``data/reference_values.json`` (a fresh copy: callers may change it)."""
    table = _all()
    if paper not in table or paper.startswith("_"):
        raise ValueError(f"unknown paper {paper!r}; expected one of ['P1', 'P2']")
    return json.loads(json.dumps(table[paper]))
