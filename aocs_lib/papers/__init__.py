"""The two papers the workbench reproduces, each in one module, and the machinery to
set our numbers beside a paper's.

A paper's printed numbers, its profiles, its table layouts and the labels of its
tables and figures live in its module and nowhere else; the library it calls knows
no paper.

- :mod:`~aocs_lib.papers.p1` — Drobysheva & Tkachev (2025), magnetically controlled
  6U cubesat: worst attitude accuracy over uncertain parameters.
- :mod:`~aocs_lib.papers.p2` — Belokonov & Lomaka (2023), BugSat-1 rotation from
  sun-sensor telemetry.

The runs a study notebook shows side by side (a paper's runs for a paper's scenario,
else the scenario alone), their labels, profiles, results files and scenarios:
:func:`runs` (:mod:`~aocs_lib.papers.side_by_side`).

A comparison table is stored in a Dataset as three variables ``tableN_ours``,
``tableN_paper``, ``tableN_abs_diff`` over the dimension ``tableN_row`` (see
:func:`table_variables`); :func:`label_tables` marks them for the report.

Layer (pyproject.toml's import-linter contracts): above the studies and telemetry; may
import studies, methods, sim, telemetry, physics and the foundations; never the report
or the face.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
import xarray as xr

from aocs_lib.io import data_path
from aocs_lib.papers.side_by_side import Runs, runs
from aocs_lib.sim.scenario import TRUTH_FIELD_NAMES

__all__ = [
    "FIELD_MODELS",
    "LaidTable",
    "Runs",
    "compare_with_paper",
    "label_tables",
    "of",
    "printed_values",
    "readable",
    "reader_labels",
    "report_tables",
    "runs",
    "table_frame",
    "table_variables",
]


@dataclass(frozen=True)
class LaidTable:
    """A paper's table as the paper prints it (its rows and columns), ours beside it.

    ``frame``: rows as printed (row labels carry their unit), columns ``P1``/``P2`` (the
    printed value), ours per run, the signed difference in the row's unit, the spread
    over the paper's open inputs and a verdict; several cases (or column groups) as the
    first level of a column MultiIndex, which the report stacks one block per case.
    ``note``: what a reader should know beside the table. ``folded``: ``(summary, row
    labels)`` pairs of rows the report folds away under ``summary`` (a matrix's nine
    entries), in the order given.
    """

    label: str
    caption: str
    frame: pd.DataFrame
    note: str = ""
    sources: tuple = ()  # result files it is read from (none: from the scenario files)
    folded: tuple = ()  # (summary, row labels): rows shown folded, e.g. a 3 x 3 matrix


#: the truth field models a scenario chooses from (``Scenario.truth_field``), as a reader
#: reads them: spelled one way in every table, caption and legend (defined with the field)
FIELD_MODELS = TRUTH_FIELD_NAMES


@functools.lru_cache(maxsize=1)
def reader_labels() -> Mapping[str, str]:
    """Every internal key a reader could meet (a case, a corner sweep, a run, a field
    model), with its reader's name: the papers' own mappings (:data:`p1.LABELS
    <aocs_lib.papers.p1.LABELS>`) and :data:`FIELD_MODELS`. Keys spelled as their
    label (``"dipole"``) are left out."""
    from types import MappingProxyType

    from aocs_lib.papers import p1

    merged = {**FIELD_MODELS, **p1.LABELS}
    return MappingProxyType({k: v for k, v in merged.items() if k != v})


@functools.lru_cache(maxsize=1)
def _names() -> Mapping[str, str]:
    """:func:`reader_labels`, the quantities of the papers' tables
    (:data:`p1_report.QUANTITY_LABELS <aocs_lib.papers.p1_report.QUANTITY_LABELS>`) and
    the registry's inputs (``"dJ11"`` -> ``"δJ₁₁ [1]"``)."""
    from aocs_lib.papers import p1_report
    from aocs_lib.parameters import INPUTS

    return {
        **{k: p.label for k, p in INPUTS.items()},
        **p1_report.QUANTITY_LABELS,
        **reader_labels(),
    }


def readable(key) -> str:
    """The reader's name of ``key``: of a case, a run or a field model
    (:func:`reader_labels`), of a quantity of a paper's table (``"J_pert[1,1]"`` ->
    ``"J̃[1,1] [kg m²]"``) or of a registered input (``"dJ11"`` -> ``"δJ₁₁ [1]"``);
    ``key`` itself when it has none. A comma-separated list of keys is read key by key
    (``"seven_params, psi"`` -> ``"7 parameters, psi"``)."""
    text = str(key)
    names = _names()
    if text in names:
        return names[text]
    if ", " in text:
        return ", ".join(names.get(part, part) for part in text.split(", "))
    return text


def report_tables(results_dir) -> list[LaidTable]:
    """Every paper table the results in ``results_dir`` allow, laid out as printed."""
    from aocs_lib.papers import p1_report

    out = list(p1_report.report_tables(results_dir))
    from aocs_lib.papers import p2

    if hasattr(p2, "report_tables"):
        out += list(p2.report_tables(results_dir))
    return out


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


def of(scenario):
    """The paper module whose reproduction ``scenario`` is (by its ``name``), or None.

    A user's own scenario has no paper: notebooks then show our numbers only.
    """
    from aocs_lib.papers import p1

    name = getattr(scenario, "name", scenario)
    return p1 if name == p1.SCENARIO else None


# ---------------------------------------------------------------------------- tables
def _flatten(d: Mapping) -> dict:
    out = {}
    for key, v in d.items():
        if isinstance(v, str | bytes) or np.ndim(v) == 0:
            out[key] = v
        else:
            arr = np.asarray(v)
            for idx in np.ndindex(arr.shape):
                out[f"{key}[{','.join(str(k + 1) for k in idx)}]"] = arr[idx].item()
    return out


def compare_with_paper(ours: Mapping, paper: Mapping) -> pd.DataFrame:
    """Our values beside the paper's, with the differences.

    Parameters
    ----------
    ours, paper : mapping of str to value
        Scalars, or nested sequences (flattened to ``key[i]`` / ``key[i,j]``, 1-based).

    Returns
    -------
    DataFrame
        Columns ``quantity``, ``ours``, ``paper``, ``abs_diff = ours - paper``,
        ``rel_diff = (ours - paper) / |paper|``. Rows: the paper's quantities in its
        order, then ours that the paper lacks. A quantity missing on one side, a
        non-numeric one, or ``paper == 0`` (for ``rel_diff``) gives NaN there; no row is
        dropped.
    """
    o, p = _flatten(ours), _flatten(paper)
    keys = list(p) + [k for k in o if k not in p]
    rows = []
    for k in keys:
        a, b = o.get(k, np.nan), p.get(k, np.nan)
        numeric = all(
            isinstance(x, int | float | np.integer | np.floating) and not isinstance(x, bool)
            for x in (a, b)
        )
        diff = float(a) - float(b) if numeric else np.nan
        rel = diff / abs(float(b)) if numeric and float(b) != 0.0 else np.nan
        rows.append({"quantity": k, "ours": a, "paper": b, "abs_diff": diff, "rel_diff": rel})
    return pd.DataFrame(rows, columns=["quantity", "ours", "paper", "abs_diff", "rel_diff"])


def table_variables(table: str, comp: pd.DataFrame, what: str, paper: str, units: str):
    """:func:`compare_with_paper` output -> ``{table}_ours/_paper/_abs_diff`` over
    ``{table}_row`` (``units`` describes the rows' units; ``paper`` is "P1" or "P2")."""
    row = f"{table}_row"
    num = lambda s: pd.to_numeric(s, errors="coerce").to_numpy(float)  # noqa: E731
    ds = xr.Dataset(
        {
            f"{table}_ours": (row, num(comp["ours"])),
            f"{table}_paper": (row, num(comp["paper"])),
            f"{table}_abs_diff": (row, num(comp["abs_diff"])),
        },
        coords={row: comp["quantity"].astype(str).to_numpy().astype(object)},
    )
    ds[f"{table}_ours"].attrs.update(units=units, long_name=f"{what}: ours")
    ds[f"{table}_paper"].attrs.update(units=units, long_name=f"{what}: {paper} printed")
    ds[f"{table}_abs_diff"].attrs.update(units=units, long_name=f"{what}: ours - {paper}")
    ds[row].attrs.update(units="1", long_name=f"row of {table}")
    return ds


def table_frame(ds: xr.Dataset, table: str) -> pd.DataFrame:
    """A stored table as a DataFrame ``quantity, ours, paper, abs_diff``."""
    row = f"{table}_row"
    return pd.DataFrame(
        {
            "quantity": ds[row].values.astype(str),
            "ours": ds[f"{table}_ours"].values,
            "paper": ds[f"{table}_paper"].values,
            "abs_diff": ds[f"{table}_abs_diff"].values,
        }
    )


def label_tables(ds: xr.Dataset, paper: str) -> xr.Dataset:
    """Mark each ``tableN_ours`` with ``paper_label`` ("P1 table N") and ``paper_value``
    (what the report index reads)."""
    for name in list(ds.data_vars):
        if name.startswith("table") and name.endswith("_ours"):
            table = name[: -len("_ours")]
            ds[name].attrs["paper_label"] = f"{paper} table {table[len('table') :]}"
            ds[name].attrs["paper_value"] = np.ravel(ds[f"{table}_paper"].values).astype(float)
    return ds
